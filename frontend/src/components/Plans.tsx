import { useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import type { Patient } from "../api/types";
import { splitFieldErrors } from "../lib/errors";
import { FINGERS, isFinger } from "../lib/fingers";
import { href } from "../lib/router";
import { formatDateTime } from "../lib/time";
import { DEG_PER_RAD, formatDeg } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { checkPassive, type FieldErrors, type PassiveForm } from "../lib/validation";
import { FormMessage, TextField } from "./Field";
import { DEFAULT_PASSIVE, PassiveFields, passiveField } from "./PassiveFields";

export type Plan = Awaited<ReturnType<typeof loadPlans>>[number];

export function loadPlans(patientId: number) {
  return unwrap(api.GET("/api/v1/patients/{patient_id}/plans", { params: { path: { patient_id: patientId } } }));
}

/** A stored passive plan's parameters as the passive form shows them (degrees). */
export function passiveFormOf(parameters: Record<string, unknown>): PassiveForm {
  const num = (k: string, fallback: string) => {
    const v = parameters[k];
    return typeof v === "number" ? String(v) : fallback;
  };
  const peak = parameters.peak_rad;
  return {
    // Rounded down to 0.1°, so the form never asks for more than the plan prescribed.
    peak_deg: typeof peak === "number" ? String(Math.floor(peak * DEG_PER_RAD * 10 + 1e-9) / 10) : DEFAULT_PASSIVE.peak_deg,
    period_s: num("period_s", DEFAULT_PASSIVE.period_s),
    repetitions: num("repetitions", DEFAULT_PASSIVE.repetitions),
    fingers: Array.isArray(parameters.fingers) ? parameters.fingers.filter(isFinger) : [...FINGERS],
    hold_peak_s: num("hold_peak_s", DEFAULT_PASSIVE.hold_peak_s),
    hold_rest_s: num("hold_rest_s", DEFAULT_PASSIVE.hold_rest_s),
  };
}

function describePlan(p: Plan): string {
  const x = p.parameters as Record<string, unknown>;
  if (p.mode !== "passive") return p.mode;
  const fingers = Array.isArray(x.fingers) && x.fingers.length < FINGERS.length ? ` · ${x.fingers.join(", ")}` : "";
  const peak = typeof x.peak_rad === "number" ? formatDeg(x.peak_rad) : "?";
  return `passive · peak ${peak} · ${String(x.period_s)} s × ${String(x.repetitions)}${fingers}`;
}

/** The patient's therapy plans: what is prescribed and how often; new ones; book from one. */
export function PlansCard({ patient }: { patient: Patient }) {
  const plans = useAsync(() => loadPlans(patient.id), [patient.id]);
  const [adding, setAdding] = useState(false);
  return (
    <section class="card" aria-labelledby="plans-title">
      <div class="section-head">
        <h2 id="plans-title">Therapy plans</h2>
        <button type="button" onClick={() => setAdding(!adding)} aria-expanded={adding}>
          {adding ? "Cancel" : "New plan"}
        </button>
      </div>
      {adding ? (
        <PlanForm
          patient={patient}
          onDone={() => {
            setAdding(false);
            plans.reload();
          }}
        />
      ) : null}
      {plans.error ? <p class="error" role="alert">{plans.error}</p> : null}
      {plans.data && plans.data.length === 0 ? (
        <p class="muted">No plan yet: a plan says what is prescribed and how often, and bookings can start from it.</p>
      ) : null}
      {plans.data && plans.data.length > 0 ? (
        <table class="list" data-testid="plans-table">
          <thead>
            <tr>
              <th scope="col">Plan</th>
              <th scope="col">Sessions</th>
              <th scope="col">Per week</th>
              <th scope="col">Prescribed</th>
              <th scope="col">
                <span class="sr-only">Actions</span>
              </th>
            </tr>
          </thead>
          <tbody>
            {plans.data.map((p) => (
              <tr key={p.id}>
                <th scope="row">{p.title}</th>
                <td>{describePlan(p)}</td>
                <td>{p.sessions_per_week}</td>
                <td>{formatDateTime(p.created_at)}</td>
                <td>
                  {p.mode === "passive" ? (
                    <a class="button small" href={href(["schedule"], { patient: patient.id, by: "patient", plan: p.id })}>
                      Book from this plan
                    </a>
                  ) : null}
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      ) : null}
    </section>
  );
}

function PlanForm({ patient, onDone }: { patient: Patient; onDone: () => void }) {
  const [title, setTitle] = useState("");
  const [perWeek, setPerWeek] = useState("3");
  const [passive, setPassive] = useState<PassiveForm>(DEFAULT_PASSIVE);
  const [errors, setErrors] = useState<FieldErrors>({});
  const [message, setMessage] = useState("");
  const [rest, setRest] = useState<string[]>([]);

  const submit = async (e: Event) => {
    e.preventDefault();
    setMessage("");
    setRest([]);
    const errs: FieldErrors = {};
    if (!title.trim()) errs.title = "give the plan a name";
    else if (title.trim().length > 128) errs.title = "at most 128 characters";
    const n = Number(perWeek);
    if (!/^\d+$/.test(perWeek.trim()) || n < 1 || n > 21) errs.sessions_per_week = "a whole number from 1 to 21";
    const params = checkPassive(passive, patient.range_of_motion?.flexion_rad ?? null);
    if (!params.ok) Object.assign(errs, params.errors);
    setErrors(errs);
    if (Object.keys(errs).length > 0 || !params.ok) {
      setMessage("Please correct the marked fields.");
      return;
    }
    try {
      await unwrap(
        api.POST("/api/v1/patients/{patient_id}/plans", {
          params: { path: { patient_id: patient.id } },
          body: { title: title.trim(), sessions_per_week: n, parameters: params.value },
        }),
      );
      onDone();
    } catch (err) {
      const info = errorInfo(err);
      const split = splitFieldErrors(info.fields, (p) =>
        p === "title" || p === "sessions_per_week" ? p : passiveField(p),
      );
      setErrors(split.byField);
      setRest(split.rest);
      setMessage(info.message);
    }
  };

  return (
    <form class="form" onSubmit={submit} noValidate data-testid="plan-form">
      <div class="row">
        <TextField id="plan-title" label="Plan" value={title} onInput={setTitle} error={errors.title} maxLength={128} hint="e.g. Passive, 4 weeks" />
        <TextField
          id="plan-per-week"
          label="Sessions per week"
          value={perWeek}
          onInput={setPerWeek}
          error={errors.sessions_per_week}
          inputMode="numeric"
          size={3}
          hint="1–21"
        />
      </div>
      <fieldset>
        <legend>Passive flexion and extension</legend>
        <PassiveFields prefix="plan" form={passive} set={setPassive} errors={errors} flexionRad={patient.range_of_motion?.flexion_rad ?? null} />
      </fieldset>
      <FormMessage message={message} rest={rest} />
      <button type="submit" class="primary" data-testid="plan-save">
        Save the plan
      </button>
    </form>
  );
}
