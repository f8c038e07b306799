import { Fragment } from "preact";
import { useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import type { Patient } from "../api/types";
import { FINGERS, type Finger, isFinger } from "../lib/fingers";
import { href } from "../lib/router";
import { formatDateTime } from "../lib/time";
import { DEG_PER_RAD, formatDeg } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { useSubmit } from "../lib/useSubmit";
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
  // Rounded down to 0.1°, so the form never asks for more than the plan prescribed.
  const deg = (rad: number) => String(Math.floor(rad * DEG_PER_RAD * 10 + 1e-9) / 10);
  const peak = parameters.peak_rad;
  const own = parameters.finger_peaks_rad;
  const finger_peaks_deg: Partial<Record<Finger, string>> = {};
  if (own && typeof own === "object") {
    for (const [f, v] of Object.entries(own)) if (isFinger(f) && typeof v === "number") finger_peaks_deg[f] = deg(v);
  }
  return {
    peak_deg: typeof peak === "number" ? deg(peak) : DEFAULT_PASSIVE.peak_deg,
    finger_peaks_deg,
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
  const own = x.finger_peaks_rad && typeof x.finger_peaks_rad === "object" ? Object.entries(x.finger_peaks_rad) : [];
  const ownText = own.length ? ` (${own.map(([f, v]) => `${f} ${typeof v === "number" ? formatDeg(v) : "?"}`).join(", ")})` : "";
  return `passive · peak ${peak}${ownText} · ${String(x.period_s)} s × ${String(x.repetitions)}${fingers}`;
}

/** The patient's therapy plans: what is prescribed and how often; new ones, edit one,
 * book from one. */
export function PlansCard({ patient }: { patient: Patient }) {
  const plans = useAsync(() => loadPlans(patient.id), [patient.id]);
  const [adding, setAdding] = useState(false);
  const [editing, setEditing] = useState<number | null>(null);
  const [saved, setSaved] = useState("");
  return (
    <section class="card" aria-labelledby="plans-title">
      <div class="section-head">
        <h2 id="plans-title">Therapy plans</h2>
        <button
          type="button"
          onClick={() => {
            setAdding(!adding);
            setEditing(null);
          }}
          aria-expanded={adding}
        >
          {adding ? "Cancel" : "New plan"}
        </button>
      </div>
      {adding ? (
        <PlanForm
          patient={patient}
          onDone={(p) => {
            setAdding(false);
            setSaved(`Plan “${p.title}” prescribed.`);
            plans.reload();
          }}
        />
      ) : null}
      {saved ? (
        <p class="notice" role="status" data-testid="plan-saved">
          {saved}
        </p>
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
              <Fragment key={p.id}>
                <tr data-testid={`plan-${p.id}`}>
                  <th scope="row">{p.title}</th>
                  <td>{describePlan(p)}</td>
                  <td>{p.sessions_per_week}</td>
                  <td>{formatDateTime(p.created_at)}</td>
                  <td class="actions">
                    {p.mode === "passive" ? (
                      <a class="button small" href={href(["schedule"], { patient: patient.id, by: "patient", plan: p.id })}>
                        Book from this plan
                      </a>
                    ) : null}{" "}
                    {p.mode === "passive" ? (
                      <button
                        type="button"
                        class="small"
                        aria-expanded={editing === p.id}
                        onClick={() => {
                          setEditing(editing === p.id ? null : p.id);
                          setAdding(false);
                        }}
                      >
                        {editing === p.id ? "Cancel" : "Edit"}
                        <span class="sr-only"> the plan “{p.title}”</span>
                      </button>
                    ) : null}
                  </td>
                </tr>
                {editing === p.id ? (
                  <tr>
                    <td colSpan={5}>
                      <PlanForm
                        patient={patient}
                        plan={p}
                        onDone={(changed) => {
                          setEditing(null);
                          setSaved(`Plan “${changed.title}” changed; bookings made from it before keep theirs.`);
                          plans.reload();
                        }}
                      />
                    </td>
                  </tr>
                ) : null}
              </Fragment>
            ))}
          </tbody>
        </table>
      ) : null}
    </section>
  );
}

/** A new plan, or changes to `plan` (sent as a PATCH of what the form holds). */
function PlanForm({ patient, plan, onDone }: { patient: Patient; plan?: Plan; onDone: (p: Plan) => void }) {
  const [title, setTitle] = useState(plan?.title ?? "");
  const [perWeek, setPerWeek] = useState(plan ? String(plan.sessions_per_week) : "3");
  const [passive, setPassive] = useState<PassiveForm>(plan ? passiveFormOf(plan.parameters) : DEFAULT_PASSIVE);
  const form = useSubmit({
    field: (p) => (p === "title" || p === "sessions_per_week" ? p : passiveField(p)),
    invalidMessage: "Please correct the marked fields.",
  });
  const { errors } = form;

  const submit = async (e: Event) => {
    e.preventDefault();
    const errs: FieldErrors = {};
    if (!title.trim()) errs.title = "give the plan a name";
    else if (title.trim().length > 128) errs.title = "at most 128 characters";
    const n = Number(perWeek);
    if (!/^\d+$/.test(perWeek.trim()) || n < 1 || n > 21) errs.sessions_per_week = "a whole number from 1 to 21";
    const params = checkPassive(passive, patient.flexion_limit_rad);
    if (!params.ok) Object.assign(errs, params.errors);
    if (form.rejected(errs) || !params.ok) return;
    const body = { title: title.trim(), sessions_per_week: n, parameters: params.value };
    const sent = await form.send(() =>
      unwrap(
        plan
          ? api.PATCH("/api/v1/patients/{patient_id}/plans/{plan_id}", {
              params: { path: { patient_id: patient.id, plan_id: plan.id } },
              body,
            })
          : api.POST("/api/v1/patients/{patient_id}/plans", { params: { path: { patient_id: patient.id } }, body }),
      ),
    );
    if (sent.ok) onDone(sent.value);
  };

  return (
    <form class="form" onSubmit={submit} noValidate data-testid={plan ? "plan-edit-form" : "plan-form"}>
      <div class="row">
        <TextField id={plan ? `plan-${plan.id}-title` : "plan-title"} label="Plan" value={title} onInput={setTitle} error={errors.title} maxLength={128} hint="e.g. Passive, 4 weeks" />
        <TextField
          id={plan ? `plan-${plan.id}-per-week` : "plan-per-week"}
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
        <PassiveFields prefix={plan ? `plan-${plan.id}` : "plan"} form={passive} set={setPassive} errors={errors} flexionRad={patient.flexion_limit_rad} />
      </fieldset>
      <FormMessage message={form.message} rest={form.rest} />
      <button type="submit" class="primary" data-testid="plan-save">
        {plan ? "Save the changes" : "Save the plan"}
      </button>
    </form>
  );
}
