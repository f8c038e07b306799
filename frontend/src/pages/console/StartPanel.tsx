import { useEffect, useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import type { Patient, Session, Station } from "../../api/types";
import { ActiveFields } from "../../components/ActiveFields";
import { EntityPicker, patientName } from "../../components/EntityPicker";
import { Field, FormMessage } from "../../components/Field";
import { DEFAULT_MIRROR, type MirrorForm, mirrorParameters } from "../../components/mirror/form";
import { MirrorFields } from "../../components/mirror/MirrorFields";
import { MirrorSettings } from "../../components/mirror/MirrorSettings";
import { DEFAULT_PASSIVE, PassiveFields, passiveField } from "../../components/PassiveFields";
import { usePatients } from "../../lib/entities";
import { useStore } from "../../lib/store";
import { addDays, formatDate, parseDay } from "../../lib/time";
import { useAsync } from "../../lib/useAsync";
import { useSubmit } from "../../lib/useSubmit";
import {
  type ActiveForm,
  checkActive,
  checkController,
  checkPassive,
  type ControllerForm,
  DEFAULT_ACTIVE,
  type FieldErrors,
  type PassiveForm,
} from "../../lib/validation";
import { follow, refreshStations, stations as stationsStore } from "../../state/live";
import { BookedToday } from "./BookedToday";
import { ControllerFields, controllerField } from "./ControllerFields";

type Mode = "passive" | "mirror" | "active";

const MODE_LABEL = { passive: "Passive", mirror: "Mirror", active: "Active (assist as needed)" } as const;

/** The start form's field of a server path (a 422's `loc`), or null for its message. */
function startField(p: string, mode: Mode): string | null {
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
}

/** A station without a session: today's bookings to start, or a new session's form. */
export function StartPanel({ station, query }: { station: Station; query: URLSearchParams }) {
  const stations = useStore(stationsStore);
  const patients = usePatients();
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
  const [mode, setMode] = useState<Mode>("passive");
  const [active, setActive] = useState<ActiveForm>(DEFAULT_ACTIVE);
  const [passive, setPassive] = useState<PassiveForm>(DEFAULT_PASSIVE);
  const [mirror, setMirror] = useState<MirrorForm>(DEFAULT_MIRROR);
  const [controller, setController] = useState<ControllerForm>({ name: "pamdash", nodes: "10", seed: "0" });
  const form = useSubmit({
    field: (p) => startField(p, mode),
    message: (info) => (info.status === 422 ? "The server refused the session; see the marked fields." : info.message),
    invalidMessage: "Please correct the marked fields.",
  });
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

  const start = async (e: Event) => {
    e.preventDefault();
    const errs: FieldErrors = {};
    if (!patientId) errs.patient = "choose a patient";
    const c = checkController(controller);
    if (!c.ok) Object.assign(errs, c.errors.name ? { controller: c.errors.name } : {}, c.errors);
    const params =
      mode === "passive" ? checkPassive(passive, flexion) : mode === "active" ? checkActive(active, flexion) : mirrorParameters(mirror);
    if (!params.ok) Object.assign(errs, params.errors);
    if (form.rejected(errs) || !c.ok || !params.ok) return;
    const sent = await form.send(
      () =>
        unwrap(
          api.POST("/api/v1/sessions", {
            body: { patient_id: Number(patientId), station_id: station.id, parameters: params.value, controller: c.value },
          }),
        ),
      "Starting the glove's control loop (a few seconds)…",
    );
    if (sent.ok) started(sent.value);
  };

  const startBooking = async (id: number) => {
    const sent = await form.send(
      () => unwrap(api.POST("/api/v1/sessions", { body: { booking_id: id } })),
      "Starting the booked session (a few seconds)…",
    );
    if (sent.ok) started(sent.value);
  };

  const booked = (bookings.data ?? []).filter((b) => b.status === "booked");
  const { errors } = form;

  return (
    <div class="start-panel">
      {booked.length > 0 ? (
        <BookedToday
          station={station}
          bookings={booked}
          patients={patients.data}
          highlight={bookingId}
          busy={form.busy}
          onStart={(id) => void startBooking(id)}
        />
      ) : null}
      <section class="card" aria-labelledby="start-title">
        <h2 id="start-title">New session on {station.name}</h2>
        <form class="form" onSubmit={start} noValidate data-testid="start-form">
          <EntityPicker
            id="start-patient"
            label="Patient"
            error={errors.patient}
            value={patientId}
            onChange={setPatientId}
            options={patients.data}
            name={patientName}
            none="Choose…"
          />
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
              <MirrorSettings
                form={mirror}
                set={setMirror}
                errors={errors}
                healthySide={patient ? (patient.affected_side === "left" ? "right" : "left") : null}
              />
            </fieldset>
          )}
          <ControllerFields controller={controller} set={setController} errors={errors} />
          <FormMessage message={form.message} rest={form.rest} />
          {form.busy ? (
            <p class="notice" role="status">
              {form.note}
            </p>
          ) : null}
          <button type="submit" class="primary big" disabled={form.busy} data-testid="start">
            Start session
          </button>
        </form>
      </section>
    </div>
  );
}
