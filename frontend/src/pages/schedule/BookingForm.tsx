import { useEffect, useMemo, useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import type { Booking, Patient, Station } from "../../api/types";
import { EntityPicker, patientName, stationName } from "../../components/EntityPicker";
import { FormMessage } from "../../components/Field";
import { DEFAULT_PASSIVE, PassiveFields, passiveField } from "../../components/PassiveFields";
import { loadPlans, passiveFormOf } from "../../components/Plans";
import { useSubmit } from "../../lib/useSubmit";
import { checkPassive, checkSlot, type FieldErrors, type PassiveForm } from "../../lib/validation";
import { ClashMessage } from "./ClashMessage";
import { clashId, slotField, slotFields } from "./slot";
import { SlotFields } from "./SlotFields";

/** Book a passive session: patient, station, slot and parameters (from a plan if asked). */
export function BookingForm({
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
  const form = useSubmit({
    field: (path) => (path === "patient_id" ? "patient" : (slotField(path) ?? passiveField(path))),
    message: (info) => (info.status === 409 ? `Not booked: ${info.message}.` : info.message),
    invalidMessage: "Please correct the marked fields.",
  });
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
    const errs: FieldErrors = {};
    if (!patientId) errs.patient = "choose a patient";
    if (!station) errs.station = "choose a station";
    const s = checkSlot(slot);
    const p = checkPassive(passive, flexion);
    if (!s.ok) Object.assign(errs, s.errors);
    if (!p.ok) Object.assign(errs, p.errors);
    if (form.rejected(errs) || !s.ok || !p.ok) return;
    const sent = await form.send(() =>
      unwrap(
        api.POST("/api/v1/bookings", {
          body: {
            patient_id: Number(patientId),
            station_id: Number(station),
            starts_at: s.value.starts_at,
            ends_at: s.value.ends_at,
            parameters: p.value,
          },
        }),
      ),
    );
    if (sent.ok) onBooked(sent.value);
    else onClash(clashId(sent.info));
  };

  const { errors } = form;
  return (
    <form class="form" onSubmit={submit} noValidate data-testid="booking-form">
      {fromPlan ? (
        <p class="notice" role="status" data-testid="booking-from-plan">
          Parameters from the plan “{fromPlan}”; change them for this booking if needed.
        </p>
      ) : null}
      <div class="row">
        <EntityPicker
          id="book-patient"
          label="Patient"
          error={errors.patient}
          value={patientId}
          onChange={setPatientId}
          options={patients}
          name={patientName}
          none="Choose…"
        />
        <EntityPicker
          id="book-station"
          label="Station"
          error={errors.station}
          value={station}
          onChange={setStationId}
          options={stations}
          name={stationName}
        />
      </div>
      <div class="row">
        <SlotFields prefix="book" slot={slot} set={setSlot} errors={errors} durationSize={5} durationHint="at most 240" />
      </div>
      <fieldset>
        <legend>Passive flexion and extension</legend>
        <PassiveFields prefix="book" form={passive} set={setPassive} errors={errors} flexionRad={flexion} />
      </fieldset>
      <FormMessage message={form.message} rest={form.rest} />
      <ClashMessage context={form.context} patientById={patientById} stationById={stationById} />
      <button type="submit" class="primary" disabled={form.busy}>
        {form.busy ? "Booking…" : "Book"}
      </button>
    </form>
  );
}
