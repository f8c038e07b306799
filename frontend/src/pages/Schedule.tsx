/**
 * The schedule: a day's or a week's bookings per station or per patient; book,
 * reschedule, cancel. A clash is the server's 409 with the clashing booking, which
 * is shown beside the form and marked in the schedule, never silently dropped.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import type { Booking, Patient, Station } from "../api/types";
import { Field, FormMessage, TextField } from "../components/Field";
import { DEFAULT_PASSIVE, PassiveFields, passiveField } from "../components/PassiveFields";
import { splitFieldErrors } from "../lib/errors";

import { href, navigate } from "../lib/router";
import { useStore } from "../lib/store";
import { addDays, formatDate, formatTime, parseDay, parseIso, weekdayName, weekStart } from "../lib/time";
import { formatDeg } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { checkPassive, checkSlot, type FieldErrors, type PassiveForm } from "../lib/validation";
import { stations as stationsStore } from "../state/live";
import { loadPlans, passiveFormOf } from "../components/Plans";

type View = "day" | "week";
type By = "station" | "patient";

function describe(b: Booking): string {
  const p = b.parameters as Record<string, unknown>;
  if (b.mode === "passive") {
    const peak = typeof p.peak_rad === "number" ? formatDeg(p.peak_rad) : "?";
    const fingers = Array.isArray(p.fingers) && p.fingers.length < 5 ? ` · ${p.fingers.join(", ")}` : "";
    return `passive · peak ${peak} · ${String(p.period_s)} s × ${String(p.repetitions)}${fingers}`;
  }
  return b.mode;
}

export function SchedulePage({ query }: { query: URLSearchParams }) {
  const view: View = query.get("view") === "week" ? "week" : "day";
  const by: By = query.get("by") === "patient" ? "patient" : "station";
  const day = parseDay(query.get("date")) ?? parseDay(formatDate(new Date())) ?? new Date();
  const patientFilter = Number(query.get("patient")) || null;
  const from = view === "week" ? weekStart(day) : day;
  const to = addDays(from, view === "week" ? 7 : 1);
  const stations = useStore(stationsStore);
  const patients = useAsync(() => unwrap(api.GET("/api/v1/patients")), []);
  const bookings = useAsync(
    () =>
      unwrap(
        api.GET("/api/v1/bookings", {
          params: {
            query: {
              start: from.toISOString(),
              end: to.toISOString(),
              ...(patientFilter ? { patient_id: patientFilter } : {}),
            },
          },
        }),
      ),
    [from.getTime(), to.getTime(), patientFilter],
  );
  const [clashId, setClashId] = useState<number | null>(null);

  const go = (p: Partial<{ view: View; by: By; date: string }>) => {
    const q: Record<string, string> = { view, by, date: formatDate(day), ...p };
    if (patientFilter) q.patient = String(patientFilter);
    navigate(["schedule"], q);
  };
  const step = view === "week" ? 7 : 1;
  const patientById = new Map((patients.data ?? []).map((p) => [p.id, p]));
  const stationById = new Map(stations.map((s) => [s.id, s]));

  return (
    <div class="page">
      <div class="page-head">
        <h1>Schedule</h1>
      </div>
      <div class="toolbar" role="toolbar" aria-label="Schedule view">
        <div class="segmented" role="group" aria-label="Period">
          <button type="button" aria-pressed={view === "day"} onClick={() => go({ view: "day" })}>
            Day
          </button>
          <button type="button" aria-pressed={view === "week"} onClick={() => go({ view: "week" })}>
            Week
          </button>
        </div>
        <button type="button" onClick={() => go({ date: formatDate(addDays(day, -step)) })} aria-label={`Previous ${view}`}>
          ‹
        </button>
        <button type="button" onClick={() => go({ date: formatDate(new Date()) })}>
          Today
        </button>
        <button type="button" onClick={() => go({ date: formatDate(addDays(day, step)) })} aria-label={`Next ${view}`}>
          ›
        </button>
        <label class="inline">
          <span class="sr-only">Date</span>
          <input
            type="date"
            value={formatDate(day)}
            onChange={(e) => {
              const v = (e.currentTarget as HTMLInputElement).value;
              if (parseDay(v)) go({ date: v });
            }}
          />
        </label>
        <div class="segmented" role="group" aria-label="Rows">
          <button type="button" aria-pressed={by === "station"} onClick={() => go({ by: "station" })}>
            Per station
          </button>
          <button type="button" aria-pressed={by === "patient"} onClick={() => go({ by: "patient" })}>
            Per patient
          </button>
        </div>
        {patientFilter ? (
          <a href={href(["schedule"], { view, by, date: formatDate(day) })}>
            Showing {patientById.get(patientFilter)?.code ?? `patient ${patientFilter}`} only · show all
          </a>
        ) : null}
      </div>

      <h2 class="period-title">
        {view === "day"
          ? `${weekdayName(day)} ${formatDate(day)}`
          : `Week of ${formatDate(from)} – ${formatDate(addDays(to, -1))}`}
      </h2>
      {bookings.error ? <p class="error" role="alert">{bookings.error}</p> : null}
      {bookings.data ? (
        <Grid
          view={view}
          by={by}
          from={from}
          bookings={bookings.data}
          stations={stations}
          patients={patients.data ?? []}
          patientFilter={patientFilter}
          clashId={clashId}
          changed={bookings.reload}
          setClash={setClashId}
          patientById={patientById}
          stationById={stationById}
        />
      ) : (
        <p class="muted">Loading…</p>
      )}

      <section class="card" aria-labelledby="book-title">
        <h2 id="book-title">Book a session</h2>
        <BookingForm
          patients={patients.data ?? []}
          stations={stations}
          day={day}
          defaultPatient={patientFilter}
          planId={Number(query.get("plan")) || null}
          onBooked={(b) => {
            setClashId(null);
            bookings.reload();
            go({ date: formatDate(parseIso(b.starts_at) ?? day) });
          }}
          onClash={setClashId}
          patientById={patientById}
          stationById={stationById}
        />
      </section>
    </div>
  );
}

interface GridProps {
  view: View;
  by: By;
  from: Date;
  bookings: Booking[];
  stations: Station[];
  patients: Patient[];
  patientFilter: number | null;
  clashId: number | null;
  changed: () => void;
  setClash: (id: number | null) => void;
  patientById: Map<number, Patient>;
  stationById: Map<number, Station>;
}

function Grid(g: GridProps) {
  const groups: { id: number; label: string }[] =
    g.by === "station"
      ? g.stations.map((s) => ({ id: s.id, label: s.name }))
      : g.patients
          .filter((p) => !g.patientFilter || p.id === g.patientFilter)
          .map((p) => ({ id: p.id, label: p.code }));
  const key = (b: Booking) => (g.by === "station" ? b.station_id : b.patient_id);
  const days = g.view === "week" ? Array.from({ length: 7 }, (_, i) => addDays(g.from, i)) : [g.from];
  const inDay = (b: Booking, d: Date) => {
    const s = parseIso(b.starts_at);
    return s !== null && s >= d && s < addDays(d, 1);
  };
  if (groups.length === 0) return <p class="muted">Nothing to show.</p>;
  return (
    <div class="schedule-scroll">
      <table class={`schedule schedule--${g.view}`} data-testid="schedule">
        <thead>
          <tr>
            <th scope="col">{g.by === "station" ? "Station" : "Patient"}</th>
            {days.map((d) => (
              <th scope="col" key={d.getTime()}>
                {weekdayName(d)} {formatDate(d).slice(5)}
              </th>
            ))}
          </tr>
        </thead>
        <tbody>
          {groups.map((grp) => (
            <tr key={grp.id}>
              <th scope="row">{grp.label}</th>
              {days.map((d) => {
                const here = g.bookings.filter((b) => key(b) === grp.id && inDay(b, d));
                return (
                  <td key={d.getTime()}>
                    {here.length === 0 ? <span class="muted small">—</span> : null}
                    {here.map((b) => (
                      <BookingChip key={b.id} b={b} {...g} />
                    ))}
                  </td>
                );
              })}
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

function BookingChip({ b, by, clashId, changed, setClash, patientById, stationById, stations }: GridProps & { b: Booking }) {
  const [editing, setEditing] = useState(false);
  const [error, setError] = useState("");
  const other = by === "station" ? patientById.get(b.patient_id)?.code ?? `patient ${b.patient_id}` : stationById.get(b.station_id)?.name ?? `station ${b.station_id}`;
  const cancel = async () => {
    setError("");
    try {
      await unwrap(api.POST("/api/v1/bookings/{booking_id}/cancel", { params: { path: { booking_id: b.id } } }));
      changed();
    } catch (e) {
      setError(errorInfo(e).message);
    }
  };
  return (
    <article
      class={`booking booking--${b.status}${clashId === b.id ? " booking--clash" : ""}`}
      data-testid={`booking-${b.id}`}
      aria-label={`Booking ${formatTime(b.starts_at, false)}–${formatTime(b.ends_at, false)}, ${other}`}
    >
      <p class="booking-time">
        {formatTime(b.starts_at, false)}–{formatTime(b.ends_at, false)}
        {clashId === b.id ? <span class="badge badge--fault">clash</span> : null}
      </p>
      <p class="booking-who">{other}</p>
      <p class="small muted">{describe(b)}</p>
      {b.status !== "booked" ? <span class={`badge badge--${b.status}`}>{b.status}</span> : null}
      {b.status === "booked" ? (
        <div class="booking-actions">
          <a class="button small" href={href(["console", b.station_id], { booking: b.id })}>
            Start
          </a>
          <button type="button" class="small" onClick={() => setEditing(!editing)} aria-expanded={editing}>
            Reschedule
          </button>
          <button type="button" class="small danger-outline" onClick={() => void cancel()}>
            Cancel
          </button>
        </div>
      ) : null}
      {error ? <p class="error small" role="alert">{error}</p> : null}
      {editing ? (
        <RescheduleForm
          b={b}
          stations={stations}
          done={() => {
            setEditing(false);
            setClash(null);
            changed();
          }}
          onClash={setClash}
        />
      ) : null}
    </article>
  );
}

function slotFields(b?: Booking, day?: Date) {
  const s = b ? parseIso(b.starts_at) : null;
  const e = b ? parseIso(b.ends_at) : null;
  const start = s ?? (() => {
    const d = new Date(day ?? new Date());
    d.setHours(Math.min(Math.max(new Date().getHours() + 1, 8), 17), 0, 0, 0);
    return d;
  })();
  const minutes = s && e ? Math.round((e.getTime() - s.getTime()) / 60000) : 30;
  const two = (n: number) => String(n).padStart(2, "0");
  return { date: formatDate(start), time: `${two(start.getHours())}:${two(start.getMinutes())}`, duration_min: String(minutes) };
}

function ClashMessage({
  context,
  patientById,
  stationById,
}: {
  context: Record<string, unknown>;
  patientById?: Map<number, Patient>;
  stationById?: Map<number, Station>;
}) {
  const c = context.clashing_booking as Booking | undefined;
  if (!c || typeof c !== "object") return null;
  return (
    <p class="clash" data-testid="clash">
      Clashes with booking {c.id}: {formatDate(parseIso(c.starts_at) ?? new Date())} {formatTime(c.starts_at, false)}–
      {formatTime(c.ends_at, false)}, {patientById?.get(c.patient_id)?.code ?? `patient ${c.patient_id}`} on{" "}
      {stationById?.get(c.station_id)?.name ?? `station ${c.station_id}`}.
    </p>
  );
}

function BookingForm({
  patients,
  stations,
  day,
  defaultPatient,
  planId,
  onBooked,
  onClash,
  patientById,
  stationById,
}: {
  patients: Patient[];
  stations: Station[];
  day: Date;
  defaultPatient: number | null;
  /** A plan of the default patient to take the parameters from (`?plan=` in the address). */
  planId: number | null;
  onBooked: (b: Booking) => void;
  onClash: (id: number | null) => void;
  patientById: Map<number, Patient>;
  stationById: Map<number, Station>;
}) {
  const [patientId, setPatientId] = useState(defaultPatient ? String(defaultPatient) : "");
  const [stationId, setStationId] = useState("");
  const [slot, setSlot] = useState(() => slotFields(undefined, day));
  const [passive, setPassive] = useState<PassiveForm>(DEFAULT_PASSIVE);
  const [errors, setErrors] = useState<FieldErrors>({});
  const [message, setMessage] = useState("");
  const [rest, setRest] = useState<string[]>([]);
  const [context, setContext] = useState<Record<string, unknown>>({});
  const [busy, setBusy] = useState(false);
  const station = stationId || (stations[0] ? String(stations[0].id) : "");
  const patient = patients.find((p) => String(p.id) === patientId);
  const flexion = useMemo(() => patient?.flexion_limit_rad ?? null, [patient]);
  const [fromPlan, setFromPlan] = useState("");
  useEffect(() => {
    if (planId === null || defaultPatient === null) return;
    let alive = true;
    loadPlans(defaultPatient).then(
      (plans) => {
        const plan = plans.find((p) => p.id === planId);
        if (!alive || !plan) return;
        setPassive(passiveFormOf(plan.parameters as Record<string, unknown>));
        setFromPlan(plan.title);
      },
      () => undefined, // the form stays as it is; the patient's page shows the plans' error
    );
    return () => {
      alive = false;
    };
  }, [planId, defaultPatient]);

  const submit = async (e: Event) => {
    e.preventDefault();
    setMessage("");
    setRest([]);
    setContext({});
    const errs: FieldErrors = {};
    if (!patientId) errs.patient = "choose a patient";
    if (!station) errs.station = "choose a station";
    const s = checkSlot(slot);
    const p = checkPassive(passive, flexion);
    if (!s.ok) Object.assign(errs, s.errors);
    if (!p.ok) Object.assign(errs, p.errors);
    setErrors(errs);
    if (Object.keys(errs).length > 0 || !s.ok || !p.ok) {
      setMessage("Please correct the marked fields.");
      return;
    }
    setBusy(true);
    try {
      const b = await unwrap(
        api.POST("/api/v1/bookings", {
          body: {
            patient_id: Number(patientId),
            station_id: Number(station),
            starts_at: s.value.starts_at,
            ends_at: s.value.ends_at,
            parameters: p.value,
          },
        }),
      );
      setMessage("");
      onBooked(b);
    } catch (err) {
      const info = errorInfo(err);
      const split = splitFieldErrors(info.fields, (path) => {
        if (path === "starts_at") return "time";
        if (path === "ends_at") return "duration_min";
        if (path === "patient_id") return "patient";
        if (path === "station_id") return "station";
        return passiveField(path);
      });
      setErrors(split.byField);
      setRest(split.rest);
      setMessage(info.status === 409 ? `Not booked: ${info.message}.` : info.message);
      setContext(info.context);
      const clash = info.context.clashing_booking as { id?: number } | undefined;
      onClash(clash?.id ?? null);
    } finally {
      setBusy(false);
    }
  };

  return (
    <form class="form" onSubmit={submit} noValidate data-testid="booking-form">
      {fromPlan ? (
        <p class="notice" role="status" data-testid="booking-from-plan">
          Parameters from the plan “{fromPlan}”; change them for this booking if needed.
        </p>
      ) : null}
      <div class="row">
        <Field id="book-patient" label="Patient" error={errors.patient}>
          {(aria) => (
            <select {...aria} value={patientId} onChange={(e) => setPatientId((e.currentTarget as HTMLSelectElement).value)}>
              <option value="">Choose…</option>
              {patients.map((p) => (
                <option key={p.id} value={String(p.id)}>
                  {p.code}
                </option>
              ))}
            </select>
          )}
        </Field>
        <Field id="book-station" label="Station" error={errors.station}>
          {(aria) => (
            <select {...aria} value={station} onChange={(e) => setStationId((e.currentTarget as HTMLSelectElement).value)}>
              {stations.map((s) => (
                <option key={s.id} value={String(s.id)}>
                  {s.name}
                </option>
              ))}
            </select>
          )}
        </Field>
      </div>
      <div class="row">
        <TextField id="book-date" label="Date" type="date" value={slot.date} onInput={(v) => setSlot({ ...slot, date: v })} error={errors.date} />
        <TextField id="book-time" label="Start" type="time" value={slot.time} onInput={(v) => setSlot({ ...slot, time: v })} error={errors.time} />
        <TextField
          id="book-duration"
          label="Duration (min)"
          value={slot.duration_min}
          inputMode="numeric"
          size={5}
          onInput={(v) => setSlot({ ...slot, duration_min: v })}
          error={errors.duration_min}
          hint="at most 240"
        />
      </div>
      <fieldset>
        <legend>Passive flexion and extension</legend>
        <PassiveFields prefix="book" form={passive} set={setPassive} errors={errors} flexionRad={flexion} />
      </fieldset>
      <FormMessage message={message} rest={rest} />
      <ClashMessage context={context} patientById={patientById} stationById={stationById} />
      <button type="submit" class="primary" disabled={busy}>
        {busy ? "Booking…" : "Book"}
      </button>
    </form>
  );
}

function RescheduleForm({
  b,
  stations,
  done,
  onClash,
}: {
  b: Booking;
  stations: Station[];
  done: () => void;
  onClash: (id: number | null) => void;
}) {
  const [slot, setSlot] = useState(() => slotFields(b));
  const [station, setStation] = useState(String(b.station_id));
  const [errors, setErrors] = useState<FieldErrors>({});
  const [message, setMessage] = useState("");
  const [context, setContext] = useState<Record<string, unknown>>({});
  const id = `resched-${b.id}`;

  const submit = async (e: Event) => {
    e.preventDefault();
    setMessage("");
    setContext({});
    const s = checkSlot(slot);
    if (!s.ok) {
      setErrors(s.errors);
      return;
    }
    setErrors({});
    try {
      await unwrap(
        api.PATCH("/api/v1/bookings/{booking_id}", {
          params: { path: { booking_id: b.id } },
          body: { starts_at: s.value.starts_at, ends_at: s.value.ends_at, station_id: Number(station) },
        }),
      );
      done();
    } catch (err) {
      const info = errorInfo(err);
      setMessage(info.status === 409 ? `Not moved: ${info.message}.` : info.message);
      setContext(info.context);
      const clash = info.context.clashing_booking as { id?: number } | undefined;
      onClash(clash?.id ?? null);
    }
  };
  return (
    <form class="form reschedule" onSubmit={submit} noValidate>
      <TextField id={`${id}-date`} label="Date" type="date" value={slot.date} onInput={(v) => setSlot({ ...slot, date: v })} error={errors.date} />
      <TextField id={`${id}-time`} label="Start" type="time" value={slot.time} onInput={(v) => setSlot({ ...slot, time: v })} error={errors.time} />
      <TextField
        id={`${id}-duration`}
        label="Duration (min)"
        value={slot.duration_min}
        inputMode="numeric"
        size={4}
        onInput={(v) => setSlot({ ...slot, duration_min: v })}
        error={errors.duration_min}
      />
      <Field id={`${id}-station`} label="Station">
        {(aria) => (
          <select {...aria} value={station} onChange={(e) => setStation((e.currentTarget as HTMLSelectElement).value)}>
            {stations.map((s) => (
              <option key={s.id} value={String(s.id)}>
                {s.name}
              </option>
            ))}
          </select>
        )}
      </Field>
      <FormMessage message={message} />
      <ClashMessage context={context} />
      <button type="submit" class="primary small">
        Move
      </button>
    </form>
  );
}

