/**
 * The session console: choose the mode, the parameters and the controller, start;
 * then, live: status and commands, per-finger plots, the 3D hand, Table 3's statistics
 * as they fill in, safety events, and the state of the glove and of the stream.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import { LIVE_STATUSES, type Patient, type Session, type SessionStart, type Station } from "../api/types";
import { ActiveFeedback } from "../components/ActiveFeedback";
import { ActiveFields } from "../components/ActiveFields";
import { EventsList } from "../components/Events";
import { Field, FormMessage, TextField } from "../components/Field";
import { LivePlots } from "../components/LivePlots";
import {
  DEFAULT_MIRROR,
  MirrorFields,
  type MirrorForm,
  MirrorSettings,
  mirrorCapabilities,
  mirrorParameters,
} from "../components/MirrorFields";
import { DEFAULT_PASSIVE, PassiveFields, passiveField } from "../components/PassiveFields";
import { SessionRecordForm } from "../components/SessionRecordForm";
import { StatsTable } from "../components/StatsTable";
import { splitFieldErrors } from "../lib/errors";
import { FINGERS, type Finger, isFinger } from "../lib/fingers";
import { href, navigate } from "../lib/router";
import { useStore } from "../lib/store";
import { addDays, formatTime, parseDay, formatDate } from "../lib/time";
import { degreesInText, formatDeg, formatNumber } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import {
  type ActiveForm,
  checkActive,
  DEFAULT_ACTIVE,
  CONTROLLER_NAMES,
  HAND_MODEL_CONTROLLERS,
  type HandModelChoice,
  type ControllerForm,
  checkController,
  checkPassive,
  type FieldErrors,
  type PassiveForm,
} from "../lib/validation";
import type { LiveSession } from "../live/session";
import { dismiss, follow, followed, refreshStations, stations as stationsStore } from "../state/live";
import { watchingLive } from "../state/auth";
import { ESTOP_KEY } from "../components/EStop";

/**
 * Keys pressed while the 3D hand has the focus go to its frame, not to this page: pass
 * Escape on, so the emergency stop's key works there too. The frame is served by this
 * server (the API's proxy), so the page may listen in it.
 */
function forwardEscape(frame: HTMLIFrameElement): void {
  const inner = frame.contentWindow;
  if (!inner) return;
  try {
    inner.addEventListener(
      "keydown",
      (e: KeyboardEvent) => {
        if (e.key === ESTOP_KEY && !e.repeat) window.dispatchEvent(new KeyboardEvent("keydown", { key: ESTOP_KEY }));
      },
      { capture: true },
    );
  } catch {
    /* another origin: nothing to listen to (the header's button still works) */
  }
}

const MODE_LABEL = { passive: "Passive", mirror: "Mirror", active: "Active (assist as needed)" } as const;

const CONTROLLER_LABEL: Record<string, string> = {
  pamdash: "pamdash (default)",
  rbfnno: "RBFNNO (the paper's research controller)",
  rbfnn: "RBFNN (unoptimised)",
  pid: "PID",
  "fuzzy-pid": "Fuzzy PID",
  bpnn: "BP neural-network PID",
  "rbfnno-ff": "RBFNNO with feed-forward",
};

export function ConsolePage({ stationId, query }: { stationId: number | null; query: URLSearchParams }) {
  const stations = useStore(stationsStore);
  const sessions = useStore(followed);
  const selected = stations.find((s) => s.id === stationId) ?? stations[0];
  const live = selected ? sessions.find((s) => s.info.get().stationId === selected.id) : undefined;

  if (stations.length === 0) return <p class="page muted">Loading the stations…</p>;
  if (!selected) return <p class="page error">No such station.</p>;
  return (
    <div class="page page--console">
      <nav class="station-tabs" aria-label="Stations">
        {stations.map((s) => (
          <a
            key={s.id}
            href={href(["console", s.id])}
            aria-current={s.id === selected.id ? "page" : undefined}
            class="station-tab"
          >
            {s.name}
            <span class="muted small"> · {s.driver_type}</span>
            {s.run_status ? <span class={`badge badge--${s.run_status}`}>{s.run_status}</span> : null}
          </a>
        ))}
      </nav>
      {live ? (
        <LiveConsole key={live.runId} live={live} station={selected} />
      ) : (
        <StartPanel station={selected} query={query} />
      )}
    </div>
  );
}

// -- starting ----------------------------------------------------------------------------

function controllerField(path: string): string | null {
  if (path === "controller.nodes") return "nodes";
  if (path === "controller.seed") return "seed";
  if (path === "controller.name") return "controller";
  if (path === "controller.hand_model") return "hand_model";
  return null;
}

function StartPanel({ station, query }: { station: Station; query: URLSearchParams }) {
  const stations = useStore(stationsStore);
  const patients = useAsync(() => unwrap(api.GET("/api/v1/patients")), []);
  const today = parseDay(formatDate(new Date())) ?? new Date();
  const bookings = useAsync(
    () =>
      unwrap(
        api.GET("/api/v1/bookings", {
          params: {
            query: { station_id: station.id, start: today.toISOString(), end: addDays(today, 1).toISOString() },
          },
        }),
      ),
    [station.id],
  );
  const [patientId, setPatientId] = useState(query.get("patient") ?? "");
  const [mode, setMode] = useState<"passive" | "mirror" | "active">("passive");
  const [active, setActive] = useState<ActiveForm>(DEFAULT_ACTIVE);
  const [passive, setPassive] = useState<PassiveForm>(DEFAULT_PASSIVE);
  const [mirror, setMirror] = useState<MirrorForm>(DEFAULT_MIRROR);
  const [mirrorCaps, setMirrorCaps] = useState<Awaited<ReturnType<typeof mirrorCapabilities>> | null>(null);
  useEffect(() => {
    if (mode === "mirror") void mirrorCapabilities().then(setMirrorCaps, () => setMirrorCaps(null));
  }, [mode]);
  const [controller, setController] = useState<ControllerForm>({ name: "pamdash", nodes: "10", seed: "0" });
  const [errors, setErrors] = useState<FieldErrors>({});
  const [message, setMessage] = useState("");
  const [rest, setRest] = useState<string[]>([]);
  const [busy, setBusy] = useState("");
  const bookingId = Number(query.get("booking")) || null;

  useEffect(() => {
    if (!patientId && patients.data && patients.data.length === 1) setPatientId(String(patients.data[0]?.id));
  }, [patients.data]);

  const patient: Patient | undefined = patients.data?.find((p) => String(p.id) === patientId);
  const flexion = patient?.flexion_limit_rad ?? null;

  const started = (run: Session) => {
    follow(run);
    void refreshStations();
  };

  const showError = (err: unknown) => {
    const info = errorInfo(err);
    const split = splitFieldErrors(info.fields, (p) => {
      if (p === "parameters.mode") return "mode";
      if (p.startsWith("parameters.source")) return "source";
      if (p === "parameters.duration_s") return "duration_s";
      if (p === "parameters.cutoff_hz") return "cutoff_hz";
      if (p.startsWith("parameters.healthy_flexion_rad")) return "healthy_flexion_deg";
      if (p === "patient_id") return "patient";
      if (mode === "active") {
        if (p === "parameters.target_rad") return "target_deg";
        if (p.startsWith("parameters.emg.channels")) return "emg_channels";
        if (p.startsWith("parameters.emg")) return "emg_name";
        if (p === "parameters.movement_s" || p === "parameters.hold_s") return p.slice("parameters.".length);
      }
      return passiveField(p) ?? controllerField(p);
    });
    setErrors(split.byField);
    setRest(split.rest);
    setMessage(info.status === 422 ? "The server refused the session; see the marked fields." : info.message);
  };

  const start = async (e: Event) => {
    e.preventDefault();
    setMessage("");
    setRest([]);
    const errs: FieldErrors = {};
    if (!patientId) errs.patient = "choose a patient";
    const c = checkController(controller);
    if (!c.ok) Object.assign(errs, c.errors.name ? { controller: c.errors.name } : {}, c.errors);
    const caps = mode === "mirror" ? await mirrorCapabilities().catch(() => null) : null;
    const params =
      mode === "passive"
        ? checkPassive(passive, flexion)
        : mode === "active"
          ? checkActive(active, flexion)
          : mirrorParameters(mirror, caps);
    if (!params.ok) Object.assign(errs, params.errors);
    setErrors(errs);
    if (Object.keys(errs).length > 0 || !c.ok || !params.ok) {
      setMessage("Please correct the marked fields.");
      return;
    }
    setBusy("Starting the glove's control loop (a few seconds)…");
    try {
      const run = await unwrap(
        api.POST("/api/v1/sessions", {
          body: {
            patient_id: Number(patientId),
            station_id: station.id,
            // Mirror parameters follow the server's schema as it is at run time (MirrorFields).
            parameters: params.value as SessionStart["parameters"],
            controller: c.value,
          },
        }),
      );
      started(run);
    } catch (err) {
      showError(err);
    } finally {
      setBusy("");
    }
  };

  const startBooking = async (id: number) => {
    setMessage("");
    setErrors({});
    setBusy("Starting the booked session (a few seconds)…");
    try {
      started(await unwrap(api.POST("/api/v1/sessions", { body: { booking_id: id } })));
    } catch (err) {
      showError(err);
    } finally {
      setBusy("");
    }
  };

  const booked = (bookings.data ?? []).filter((b) => b.status === "booked");
  const patientCode = (id: number) => patients.data?.find((p) => p.id === id)?.code ?? `patient ${id}`;

  return (
    <div class="start-panel">
      {booked.length > 0 ? (
        <section class="card" aria-labelledby="today-title">
          <h2 id="today-title">Booked today on {station.name}</h2>
          <ul class="today">
            {booked.map((b) => (
              <li key={b.id} class={bookingId === b.id ? "highlight" : ""}>
                <span>
                  {formatTime(b.starts_at, false)}–{formatTime(b.ends_at, false)} · {patientCode(b.patient_id)} · {b.mode}
                </span>
                <button type="button" class="primary" disabled={Boolean(busy)} onClick={() => void startBooking(b.id)}>
                  Start this booking
                </button>
              </li>
            ))}
          </ul>
        </section>
      ) : null}
      <section class="card" aria-labelledby="start-title">
        <h2 id="start-title">New session on {station.name}</h2>
        <form class="form" onSubmit={start} noValidate data-testid="start-form">
          <Field id="start-patient" label="Patient" error={errors.patient}>
            {(aria) => (
              <select {...aria} value={patientId} onChange={(e) => setPatientId((e.currentTarget as HTMLSelectElement).value)}>
                <option value="">Choose…</option>
                {(patients.data ?? []).map((p) => (
                  <option key={p.id} value={String(p.id)}>
                    {p.code}
                  </option>
                ))}
              </select>
            )}
          </Field>
          <Field id="start-mode" label="Mode" error={errors.mode}>
            {(aria) => (
              <div class="segmented" role="radiogroup" id={aria.id} aria-invalid={aria["aria-invalid"]} aria-describedby={aria["aria-describedby"]}>
                {(["passive", "mirror", "active"] as const).map((m) => (
                  <label class="check" key={m}>
                    <input type="radio" name="mode" value={m} checked={mode === m} onChange={() => setMode(m)} />
                    {MODE_LABEL[m]}
                  </label>
                ))}
              </div>
            )}
          </Field>
          {mode === "active" ? (
            <fieldset>
              <legend>Active: the patient starts, the glove helps as needed</legend>
              <ActiveFields form={active} set={setActive} errors={errors} />
            </fieldset>
          ) : mode === "passive" ? (
            <fieldset>
              <legend>Passive flexion and extension</legend>
              <PassiveFields prefix="start" form={passive} set={setPassive} errors={errors} flexionRad={flexion} />
            </fieldset>
          ) : (
            <fieldset>
              <legend>Mirror: the healthy hand drives the affected one</legend>
              <MirrorFields
                form={mirror}
                set={setMirror}
                errors={errors}
                patientId={patientId ? Number(patientId) : null}
                station={station.id}
                stations={stations}
              />
              {mirrorCaps?.hasSettings ? (
                <MirrorSettings
                  form={mirror}
                  set={setMirror}
                  errors={errors}
                  healthySide={patient ? (patient.affected_side === "left" ? "right" : "left") : null}
                />
              ) : null}
            </fieldset>
          )}
          <Field id="start-controller" label="Controller" error={errors.controller}>
            {(aria) => (
              <select
                {...aria}
                value={controller.name}
                onChange={(e) => setController({ ...controller, name: (e.currentTarget as HTMLSelectElement).value })}
              >
                {CONTROLLER_NAMES.map((n) => (
                  <option key={n} value={n}>
                    {CONTROLLER_LABEL[n] ?? n}
                  </option>
                ))}
              </select>
            )}
          </Field>
          {HAND_MODEL_CONTROLLERS.includes(controller.name) ? (
            <Field id="start-hand-model" label="Patient's hand" error={errors.hand_model}>
              {(aria) => (
                <select
                  {...aria}
                  value={controller.hand_model ?? ""}
                  onChange={(e) =>
                    setController({ ...controller, hand_model: (e.currentTarget as HTMLSelectElement).value as HandModelChoice })
                  }
                >
                  <option value="">As the clinic has set it (identify first, unless switched off)</option>
                  <option value="identify">Identify it first (13 s of small steps)</option>
                  <option value="previous">Start from the hand identified last time</option>
                  <option value="nominal">Do not identify (the glove's nominal model)</option>
                </select>
              )}
            </Field>
          ) : null}
          <details class="fold">
            <summary>Controller settings</summary>
            <div class="row">
              <TextField
                id="start-nodes"
                label="RBF hidden nodes"
                value={controller.nodes}
                inputMode="numeric"
                size={4}
                onInput={(v) => setController({ ...controller, nodes: v })}
                error={errors.nodes}
                hint="2–50; the paper uses 10"
              />
              <TextField
                id="start-seed"
                label="Seed"
                value={controller.seed}
                inputMode="numeric"
                size={8}
                onInput={(v) => setController({ ...controller, seed: v })}
                error={errors.seed}
                hint="k-means++ seeding; the same seed gives the same run"
              />
            </div>
          </details>
          <FormMessage message={message} rest={rest} />
          {busy ? (
            <p class="notice" role="status">
              {busy}
            </p>
          ) : null}
          <button type="submit" class="primary big" disabled={Boolean(busy)} data-testid="start">
            Start session
          </button>
        </form>
      </section>
    </div>
  );
}

// -- live ----------------------------------------------------------------------------------

/** The time, `performance.now()`, renewed every `ms`; `null` stops the clock. */
function useNow(ms: number | null): number {
  const [now, setNow] = useState(performance.now());
  useEffect(() => {
    if (ms === null) return;
    const t = window.setInterval(() => setNow(performance.now()), ms);
    return () => window.clearInterval(t);
  }, [ms]);
  return now;
}

const HAND_KEY = "pamdash.hand";

/** Why a session was stopped early, as a clinician records it; the server keeps it as
 * the session's end reason (at most 500 characters). */
export const STOP_REASONS = [
  "patient asked to stop",
  "pain",
  "fatigue",
  "spasticity or cramp",
  "glove fit or equipment",
  "time (planned end)",
  "other",
] as const;
const STOP_DETAIL_MAX = 400;

function stopReason(why: string, detail: string): string {
  const d = detail.trim().slice(0, STOP_DETAIL_MAX);
  return `${why}${d ? ` (${d})` : ""}`;
}

const LINK_ALARMS = new Set(["link_lost", "frame_stale", "device_unhealthy"]);

function gloveState(live: LiveSession, now: number, stream: string, status: string, lastLinkAlarm: string | null) {
  if (stream === "ended") return { level: "ok", text: "session ended" };
  if (live.newest === null) return { level: "warn", text: "waiting for the first reading" };
  const age = (now - live.lastSampleAt) / 1000;
  if (stream !== "live") return { level: "warn", text: `last reading ${age.toFixed(0)} s ago` };
  if (age > 1.5) return { level: "bad", text: `no reading for ${age.toFixed(0)} s` };
  if (status === "faulted" && lastLinkAlarm) return { level: "bad", text: `link fault: ${lastLinkAlarm.replaceAll("_", " ")}` };
  const missing = FINGERS.filter((_, i) => live.newest?.measured_rad[i] === null);
  if (missing.length) return { level: "warn", text: `no reading from: ${missing.join(", ")}` };
  return { level: "ok", text: "connected, readings arriving" };
}

/** A chamber below this measured pressure counts as vented, kPa gauge (sensor noise and
 * the residue of a chamber that has just been opened stay below it). */
export const VENTED_KPA = 10;
/** How often the glove indicator is redrawn, ms: as often as the numeric readouts. */
const INDICATOR_MS = 100;

/**
 * The glove's state as seen from the door: vented, pressurised or faulted, from the
 * measured chamber pressures (not from the session's status), with a word and a symbol
 * beside the colour.
 */
function GloveIndicator({ live, stream, status }: { live: LiveSession; stream: string; status: string }) {
  // Its own clock, at the readouts' rate: on the console's 0.5 s one it said VENTED while
  // the readout beside it already showed a chamber at 32 kPa in a 4 s cycle.
  const now = useNow(stream === "ended" ? null : INDICATOR_MS); // nothing changes once ended
  const m = live.newest;
  const measured = m ? [...m.pressure_a_kpa, ...m.pressure_b_kpa].filter((x): x is number => x !== null) : [];
  const peak = measured.length ? Math.max(...measured) : Number.NaN;
  const age = (now - live.lastSampleAt) / 1000;
  let level: "vented" | "pressurised" | "faulted" | "unknown";
  let word: string;
  let detail: string;
  if (stream === "ended") {
    level = "unknown";
    word = "NOT MEASURED";
    detail = `since the session ended; the server vents the glove at the end${Number.isFinite(peak) ? ` (last reading ${formatNumber(peak, 1, "kPa")})` : ""}`;
  } else if (!m || !Number.isFinite(peak) || age > 1.5) {
    level = "unknown";
    word = "UNKNOWN";
    detail = m ? `no pressure reading for ${age.toFixed(0)} s` : "waiting for the first reading";
  } else if (status === "faulted") {
    level = "faulted";
    word = "FAULTED";
    detail = peak < VENTED_KPA ? `vented: every chamber below ${VENTED_KPA} kPa` : `venting: up to ${formatNumber(peak, 1, "kPa")} still measured`;
  } else if (peak < VENTED_KPA) {
    level = "vented";
    word = "VENTED";
    detail = `every chamber below ${VENTED_KPA} kPa`;
  } else {
    level = "pressurised";
    word = "PRESSURISED";
    detail = `up to ${formatNumber(peak, 1, "kPa")} measured`;
  }
  const symbol = { vented: "○", pressurised: "▲", faulted: "✖", unknown: "?" }[level];
  return (
    <p class={`glove-indicator glove-indicator--${level}`} data-testid="glove-indicator" data-level={level} role="status">
      <span class="glove-indicator-symbol" aria-hidden="true">
        {symbol}
      </span>{" "}
      <strong>Glove {word}</strong> <span class="small">{detail}</span>
    </p>
  );
}

/** After a fault: are the valves really closed? From the newest sample's commands. */
function VentState({ live }: { live: LiveSession }) {
  const m = live.newest;
  if (!m) return null;
  const commands = [...m.command_a_kpa, ...m.command_b_kpa].filter((x): x is number => x !== null);
  const highest = commands.length ? Math.max(...commands.map(Math.abs)) : Number.NaN;
  const measured = [...m.pressure_a_kpa, ...m.pressure_b_kpa].filter((x): x is number => x !== null);
  const peak = measured.length ? Math.max(...measured) : Number.NaN;
  return (
    <p data-testid="vent-state">
      {highest === 0
        ? "Every valve is commanded to 0 kPa (vented)"
        : `Highest valve command: ${formatNumber(highest, 1, "kPa")}`}
      {Number.isFinite(peak) ? `; highest measured chamber pressure ${formatNumber(peak, 1, "kPa")}.` : "."}
    </p>
  );
}

function IdentifyingState({ live }: { live: LiveSession }) {
  const p = live.newest?.identifying;
  if (p === null || p === undefined) return null;
  return (
    <p class="banner" role="status" data-testid="identifying">
      Identifying the patient's hand before tracking: small pressure steps, {Math.round(p * 100)} % done. The
      prescribed movement starts after.
    </p>
  );
}

function LiveConsole({ live, station }: { live: LiveSession; station: Station }) {
  const info = useStore(live.info);
  const now = useNow(500);
  const [confirmStop, setConfirmStop] = useState(false);
  const [stopWhy, setStopWhy] = useState<string>(STOP_REASONS[0] ?? "");
  const [stopDetail, setStopDetail] = useState("");
  const [showHand, setShowHandState] = useState(() => localStorage.getItem(HAND_KEY) !== "hidden");
  const setShowHand = (on: boolean) => {
    localStorage.setItem(HAND_KEY, on ? "shown" : "hidden");
    setShowHandState(on);
  };
  const [commandError, setCommandError] = useState("");
  const [busy, setBusy] = useState(false);
  const session = info.session;
  const patient = useAsync(
    () =>
      session?.patient_id
        ? unwrap(api.GET("/api/v1/patients/{patient_id}", { params: { path: { patient_id: session.patient_id as number } } }))
        : Promise.resolve(null),
    [session?.patient_id],
  );
  const params = (session?.settings?.parameters ?? {}) as Record<string, unknown>;
  const driven: Finger[] = Array.isArray(params.fingers) ? params.fingers.filter(isFinger) : [...FINGERS];
  const peakRad = typeof params.peak_rad === "number" ? params.peak_rad : 1;
  const ended = info.stream === "ended";
  const status = ended ? (info.session?.status ?? info.status) : info.status;
  const lastLink = [...info.events].reverse().find((e) => LINK_ALARMS.has(e.alarm))?.alarm ?? null;
  const glove = gloveState(live, now, info.stream, status, lastLink);
  const liveStatus = LIVE_STATUSES.includes(status) && !ended;
  // A therapist watching a running session is present, hands on the keyboard or not.
  useEffect(() => (liveStatus ? watchingLive() : undefined), [liveStatus]);

  const command = async (verb: "pause" | "resume" | "stop" | "reset") => {
    setCommandError("");
    setBusy(true);
    const path = { params: { path: { run_id: live.runId } } };
    try {
      const run =
        verb === "pause"
          ? await unwrap(api.POST("/api/v1/sessions/{run_id}/pause", path))
          : verb === "resume"
            ? await unwrap(api.POST("/api/v1/sessions/{run_id}/resume", path))
            : verb === "stop"
              ? await unwrap(
                  api.POST("/api/v1/sessions/{run_id}/stop", { ...path, body: { reason: stopReason(stopWhy, stopDetail) } }),
                )
              : await unwrap(api.POST("/api/v1/sessions/{run_id}/reset", path));
      live.info.set({ ...live.info.get(), status: run.status, fault: run.fault ?? null, session: run.ended_at ? run : live.info.get().session });
      void refreshStations(); // the station tabs say the same at once, not at the next poll
    } catch (e) {
      setCommandError(errorInfo(e).message);
    } finally {
      setBusy(false);
      setConfirmStop(false);
    }
  };

  const statRows = useMemo(
    () =>
      FINGERS.map((f, i) => ({
        finger: f,
        samples: info.stats[i]?.samples ?? 0,
        maxErrorRad: info.stats[i]?.maxErrorRad ?? null,
        meanErrorRad: info.stats[i]?.meanErrorRad ?? null,
        rmseRad: info.stats[i]?.rmseRad ?? null,
        reachedFlexionRad: info.stats[i]?.reachedFlexionRad ?? null,
      })),
    [info.stats],
  );

  return (
    <div class="live" data-testid="live-console" data-status={status} data-run={live.runId}>
      <section class={`status-panel status-panel--${status}`} aria-labelledby="status-title">
        <div class="status-main">
          <h1 id="status-title">
            <span class="status-word" data-testid="run-status">
              {status.toUpperCase()}
            </span>
            <span class="muted">
              {" "}
              session {live.runId} · {patient.data?.code ?? "…"} · {station.name}
            </span>
          </h1>
          <p class="muted small">
            {session?.mode ?? "passive"}
            {typeof params.peak_rad === "number" ? ` · peak ${formatDeg(params.peak_rad)}` : ""}
            {typeof params.period_s === "number" ? ` · ${params.period_s} s × ${String(params.repetitions)}` : ""}
            {` · ${driven.length === 5 ? "whole hand" : driven.join(", ")}`}
            {session ? ` · ${session.controller}` : ""}
          </p>
        </div>
        <GloveIndicator live={live} stream={info.stream} status={status} />
        <IdentifyingState live={live} />
        <div class="connections" aria-label="Connections">
          <p class={`conn conn--${glove.level}`} data-testid="glove-state">
            <span class="dot" aria-hidden="true" /> Glove ({station.driver_type}): {glove.text}
          </p>
          <p class={`conn conn--${info.stream === "live" || info.stream === "ended" ? "ok" : info.stream === "refused" ? "bad" : "warn"}`} data-testid="stream-state">
            <span class="dot" aria-hidden="true" /> Live stream: {info.stream}
            {info.streamDetail ? ` (${info.streamDetail})` : ""}
            {info.reconnects ? ` · reconnected ${info.reconnects}×` : ""}
          </p>
        </div>
        <div class="commands" role="group" aria-label="Session commands">
          {status === "running" ? (
            <button type="button" class="big" disabled={busy} onClick={() => void command("pause")} data-testid="pause">
              Pause
            </button>
          ) : null}
          {status === "paused" ? (
            <button type="button" class="big primary" disabled={busy} onClick={() => void command("resume")} data-testid="resume">
              Resume
            </button>
          ) : null}
          {liveStatus && !confirmStop ? (
            <button type="button" class="big" disabled={busy} onClick={() => setConfirmStop(true)} data-testid="stop">
              Stop session
            </button>
          ) : null}
          {liveStatus && confirmStop ? (
            <span class="confirm" role="group" aria-label="End the session">
              End the session now? Why:{" "}
              <select aria-label="Reason for stopping" value={stopWhy} onChange={(e) => setStopWhy((e.currentTarget as HTMLSelectElement).value)} data-testid="stop-reason">
                {STOP_REASONS.map((r) => (
                  <option key={r} value={r}>
                    {r}
                  </option>
                ))}
              </select>{" "}
              <input
                type="text"
                aria-label="Details (optional)"
                placeholder="details (optional)"
                maxLength={STOP_DETAIL_MAX}
                value={stopDetail}
                onInput={(e) => setStopDetail((e.currentTarget as HTMLInputElement).value)}
                data-testid="stop-detail"
              />{" "}
              <button type="button" class="danger" onClick={() => void command("stop")} data-testid="stop-confirm">
                End session
              </button>{" "}
              <button type="button" onClick={() => setConfirmStop(false)}>
                Keep going
              </button>
            </span>
          ) : null}
        </div>
        {commandError ? (
          <p class="error" role="alert">
            {commandError}
          </p>
        ) : null}
      </section>

      {status === "faulted" && !ended ? (
        <section class="fault-panel" role="alert" aria-labelledby="fault-title" data-testid="fault-panel">
          <h2 id="fault-title">Faulted: the glove is vented</h2>
          <p data-testid="fault-reason">{info.fault ? degreesInText(info.fault) : "a latching safety alarm"}</p>
          <VentState live={live} />
          <p>
            Check the patient and the glove. Resetting is your decision; the session then stays paused until you
            resume it.
          </p>
          <button type="button" class="big primary" disabled={busy} onClick={() => void command("reset")} data-testid="reset">
            Reset the fault
          </button>
        </section>
      ) : null}

      {ended ? (
        <section class="ended-panel" aria-labelledby="ended-title" data-testid="ended-panel">
          <h2 id="ended-title">
            Session ended: {info.session?.status ?? status}
            {info.session?.end_reason ? <span class="muted"> ({degreesInText(info.session.end_reason)})</span> : null}
          </h2>
          <a class="button primary big" href={href(["sessions", live.runId])} data-testid="open-summary">
            Open the summary
          </a>{" "}
          <button
            type="button"
            class="big"
            onClick={() => {
              dismiss(live);
              navigate(["console", station.id]);
            }}
          >
            New session
          </button>
        </section>
      ) : null}

      {info.active ? (
        <ActiveFeedback
          live={live}
          active={info.active}
          reps={info.repetitions}
          planned={typeof params.repetitions === "number" ? params.repetitions : null}
        />
      ) : null}

      <div class="console-grid">
        <div class="console-plots">
          <h2 class="sr-only">Live plots per finger</h2>
          <LivePlots
            live={live}
            driven={driven}
            peakRad={peakRad}
            desiredLabel={session?.mode === "mirror" ? "healthy hand (mapped)" : "desired"}
          />
        </div>
        <aside class="console-side">
          <section class="card hand" aria-labelledby="hand-title">
            <div class="section-head">
              <h2 id="hand-title">3D hand</h2>
              <button type="button" class="small" onClick={() => setShowHand(!showHand)} aria-pressed={!showHand}>
                {showHand ? "Hide" : "Show"}
              </button>
            </div>
            {showHand ? (
              <>
                <p class="muted small">Measured pose solid, desired pose as a ghost.</p>
                <iframe
                  src={station.hand_view_path}
                  onLoad={(e) => forwardEscape(e.currentTarget as HTMLIFrameElement)}
                  title={`3D hand of ${station.name}: measured pose, desired as a ghost`}
                  class="hand-frame"
                  data-testid="hand-frame"
                />
              </>
            ) : (
              <p class="muted small">Hidden (it draws in software on a machine without a GPU).</p>
            )}
          </section>
          <section class="card" aria-labelledby="record-title">
            <h2 id="record-title">Clinical record</h2>
            <SessionRecordForm runId={live.runId} phase={ended ? "ended" : "live"} />
          </section>
          <section class="card" aria-labelledby="stats-title">
            <h2 id="stats-title">Tracking statistics</h2>
            <StatsTable
              rows={statRows}
              driven={driven}
              caption={`Since the start, from ${info.samples} live samples (Table 3's format; the summary's use every stored sample)`}
              testId="live-stats"
            />
          </section>
          <section class="card" aria-labelledby="events-title">
            <h2 id="events-title">Safety events</h2>
            <EventsList events={info.events} testId="live-events" />
          </section>
        </aside>
      </div>
    </div>
  );
}
