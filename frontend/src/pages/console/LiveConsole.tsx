import { useEffect, useMemo } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import { LIVE_STATUSES, type Station } from "../../api/types";
import { ActiveFeedback } from "../../components/ActiveFeedback";
import { EventsList } from "../../components/Events";
import { LivePlots } from "../../components/LivePlots";
import { SessionRecordForm } from "../../components/SessionRecordForm";
import { StatsTable } from "../../components/StatsTable";
import { FINGERS, type Finger, isFinger } from "../../lib/fingers";
import { useStore } from "../../lib/store";
import { formatDeg } from "../../lib/units";
import { useAsync } from "../../lib/useAsync";
import { useNow } from "../../lib/useNow";
import { useSubmit } from "../../lib/useSubmit";
import type { LiveSession } from "../../live/session";
import { watchingLive } from "../../state/auth";
import { refreshStations } from "../../state/live";
import { EndedPanel } from "./EndedPanel";
import { FaultPanel } from "./FaultPanel";
import { GloveIndicator } from "./GloveIndicator";
import { gloveState, LINK_ALARMS } from "./gloveState";
import { HandCard } from "./HandCard";
import { IdentifyingState } from "./IdentifyingState";
import { PatientInstruction } from "./PatientInstruction";
import { type Command, SessionCommands } from "./SessionCommands";

/** A session on the station, live or just ended: its status, commands, plots and records. */
export function LiveConsole({ live, station }: { live: LiveSession; station: Station }) {
  const info = useStore(live.info);
  const now = useNow(500);
  const commands = useSubmit();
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

  const command = async (verb: Command, reason = "") => {
    const path = { params: { path: { run_id: live.runId } } };
    const sent = await commands.send(() =>
      verb === "pause"
        ? unwrap(api.POST("/api/v1/sessions/{run_id}/pause", path))
        : verb === "resume"
          ? unwrap(api.POST("/api/v1/sessions/{run_id}/resume", path))
          : verb === "stop"
            ? unwrap(api.POST("/api/v1/sessions/{run_id}/stop", { ...path, body: { reason } }))
            : unwrap(api.POST("/api/v1/sessions/{run_id}/reset", path)),
    );
    if (!sent.ok) return;
    const run = sent.value;
    live.info.set({ ...live.info.get(), status: run.status, fault: run.fault ?? null, session: run.ended_at ? run : live.info.get().session });
    void refreshStations(); // the station tabs say the same at once, not at the next poll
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
        <SessionCommands status={status} live={liveStatus} busy={commands.busy} command={command} />
        {commands.message ? (
          <p class="error" role="alert">
            {commands.message}
          </p>
        ) : null}
      </section>

      {status === "faulted" && !ended ? (
        <FaultPanel live={live} fault={info.fault} busy={commands.busy} onReset={() => void command("reset")} />
      ) : null}

      {ended ? <EndedPanel live={live} session={info.session} status={status} station={station} /> : null}

      {status === "running" && !ended ? <PatientInstruction instruction={info.instruction} /> : null}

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
          <HandCard station={station} />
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
