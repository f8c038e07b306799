import { useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import { FINGERS, FINGER_LABEL, type Finger } from "../lib/fingers";
import {
  type AshworthForm,
  checkArat,
  checkAshworth,
  checkBoxAndBlock,
  checkFuglMeyer,
  type EnteredForm,
  FUGL_MEYER_ITEMS,
  FUGL_MEYER_MAX,
  type FuglMeyerPart,
  headline,
  MAS_GRADES,
  type MasGrade,
  SCALE_LIMITS,
  SCALE_NAMES,
  SCALE_TITLE,
  type ScaleEntry,
  type ScaleName,
} from "../lib/scales";
import { formatDate, formatDateTime, formatTime } from "../lib/time";
import { useSubmit } from "../lib/useSubmit";
import type { Checked } from "../lib/validation";
import { Field, FormMessage, TextField } from "./Field";

export function loadScales(patientId: number) {
  return unwrap(api.GET("/api/v1/patients/{patient_id}/scales", { params: { path: { patient_id: patientId } } }));
}

/** The clinical scales card: enter one, see what was entered, retract one entered in error. */
export function ScalesCard({
  patientId,
  entries,
  error,
  onChanged,
}: {
  patientId: number;
  entries: ScaleEntry[] | undefined;
  error: string | undefined;
  onChanged: () => void;
}) {
  const [entering, setEntering] = useState<ScaleName | "">("");
  return (
    <section class="card" aria-labelledby="scales-title" data-testid="scales-card">
      <div class="section-head">
        <h2 id="scales-title">Clinical scales</h2>
        <label>
          Enter{" "}
          <select
            value={entering}
            data-testid="scale-choice"
            onChange={(e) => setEntering((e.currentTarget as HTMLSelectElement).value as ScaleName | "")}
          >
            <option value="">choose a scale…</option>
            {SCALE_NAMES.map((s) => (
              <option key={s} value={s}>
                {SCALE_TITLE[s]}
              </option>
            ))}
          </select>
        </label>
      </div>
      <p class="muted small">Scored by the therapist with the scale's own form; the item wording here is a reminder, not the scale's text.</p>
      {entering ? (
        <ScaleForm
          key={entering}
          scale={entering}
          patientId={patientId}
          onDone={() => {
            setEntering("");
            onChanged();
          }}
        />
      ) : null}
      {error ? <p class="error">{error}</p> : null}
      {entries && entries.length === 0 ? <p class="muted">No scales entered yet.</p> : null}
      {entries && entries.length > 0 ? <ScaleList patientId={patientId} entries={entries} onChanged={onChanged} /> : null}
    </section>
  );
}

function ScaleList({ patientId, entries, onChanged }: { patientId: number; entries: ScaleEntry[]; onChanged: () => void }) {
  const [retracting, setRetracting] = useState<number | null>(null);
  return (
    <table class="list" data-testid="scales-table">
      <thead>
        <tr>
          <th scope="col">Assessed</th>
          <th scope="col">Scale</th>
          <th scope="col">Result</th>
          <th scope="col">Notes</th>
          <th scope="col">Entered by</th>
          <th scope="col" />
        </tr>
      </thead>
      <tbody>
        {[...entries].reverse().map((e) => (
          <tr key={e.id}>
            <td>{formatDateTime(e.assessed_at)}</td>
            <td>{SCALE_TITLE[e.scale]}</td>
            <td>{headline(e)}</td>
            <td class="notes">{e.notes ?? ""}</td>
            <td>{e.entered_by ?? "—"}</td>
            <td>
              {retracting === e.id ? (
                <Retract patientId={patientId} id={e.id} onCancel={() => setRetracting(null)} onDone={onChanged} />
              ) : (
                <button type="button" onClick={() => setRetracting(e.id)}>
                  Retract
                </button>
              )}
            </td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}

function Retract({ patientId, id, onCancel, onDone }: { patientId: number; id: number; onCancel: () => void; onDone: () => void }) {
  const [reason, setReason] = useState("");
  const form = useSubmit({ field: (p) => (p === "reason" ? p : null) });
  const send = async (e: Event) => {
    e.preventDefault();
    const why = reason.trim().replace(/\s+/g, " ");
    if (form.rejected(why.length < 3 ? { reason: "say why (at least 3 characters): it is kept in the audit log" } : {})) return;
    const sent = await form.send(() =>
      unwrap(
        api.DELETE("/api/v1/patients/{patient_id}/scales/{record_id}", {
          params: { path: { patient_id: patientId, record_id: id }, query: { reason: why } },
        }),
      ),
    );
    if (sent.ok) onDone();
  };
  const error = form.errors.reason ?? form.message;
  return (
    <form class="row" onSubmit={send} noValidate>
      <TextField id={`retract-${id}`} label="Why retract it?" value={reason} onInput={setReason} error={error} maxLength={500} />
      <button type="submit" class="danger">
        Retract
      </button>
      <button type="button" onClick={onCancel}>
        Keep
      </button>
    </form>
  );
}

// -- the forms -----------------------------------------------------------------------------

function useEntered(): [EnteredForm, (f: Partial<EnteredForm>) => void] {
  const opened = new Date();
  const [f, setF] = useState<EnteredForm>({ date: formatDate(opened), time: formatTime(opened.toISOString(), false), notes: "" });
  return [f, (part) => setF({ ...f, ...part })];
}

/** One scale's form: the scale's own fields between when it was assessed and the notes. */
function ScaleForm({ scale, patientId, onDone }: { scale: ScaleName; patientId: number; onDone: () => void }) {
  const [when, setWhen] = useEntered();
  const [fm, setFm] = useState<Record<string, "" | "0" | "1" | "2">>({});
  const [total, setTotal] = useState("");
  const [blocks, setBlocks] = useState({ affected: "", unaffected: "" });
  const [grades, setGrades] = useState<Record<Finger, "" | MasGrade>>({ thumb: "", index: "", middle: "", ring: "", little: "" });
  // The server's paths are the form's field names (wrist.circumduction, fingers.thumb…).
  const form = useSubmit({ field: (p) => (p === "request" ? null : p) });
  const { errors } = form;
  const path = { params: { path: { patient_id: patientId } } };

  const submit = async (e: Event) => {
    e.preventDefault();
    const send = async <T,>(checked: Checked<T>, post: (body: T) => Promise<unknown>) => {
      if (form.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
      const sent = await form.send(() => post(checked.value));
      if (sent.ok) onDone();
    };
    if (scale === "fugl-meyer") {
      await send(checkFuglMeyer({ ...when, scores: fm }), (body) =>
        unwrap(api.POST("/api/v1/patients/{patient_id}/scales/fugl-meyer", { ...path, body })),
      );
    } else if (scale === "arat") {
      await send(checkArat({ ...when, total }), (body) => unwrap(api.POST("/api/v1/patients/{patient_id}/scales/arat", { ...path, body })));
    } else if (scale === "box-and-block") {
      await send(checkBoxAndBlock({ ...when, ...blocks }), (body) =>
        unwrap(api.POST("/api/v1/patients/{patient_id}/scales/box-and-block", { ...path, body })),
      );
    } else {
      const form: AshworthForm = { ...when, grades };
      await send(checkAshworth(form), (body) =>
        unwrap(api.POST("/api/v1/patients/{patient_id}/scales/modified-ashworth", { ...path, body })),
      );
    }
  };

  return (
    <form class="form" onSubmit={submit} noValidate data-testid={`scale-form-${scale}`}>
      <h3>{SCALE_TITLE[scale]}</h3>
      <div class="row">
        <TextField id="scale-date" label="Assessed on" type="date" value={when.date} onInput={(date) => setWhen({ date })} error={errors.assessed_at} />
        <TextField id="scale-time" label="at" type="time" value={when.time} onInput={(time) => setWhen({ time })} error={errors.assessed_time} />
      </div>
      {scale === "fugl-meyer"
        ? (Object.keys(FUGL_MEYER_ITEMS) as FuglMeyerPart[]).map((part) => (
            <fieldset key={part} class={errors[part] ? "field--invalid" : ""}>
              <legend>
                {part === "wrist" ? "Wrist" : "Hand"} (0–{FUGL_MEYER_MAX[part]}): each item 0 cannot · 1 partly · 2 fully
              </legend>
              {errors[part] ? (
                <small class="error" role="alert">
                  {errors[part]}
                </small>
              ) : null}
              <div class="scale-items">
                {FUGL_MEYER_ITEMS[part].map(([key, label]) => (
                  <Field key={key} id={`fm-${part}-${key}`} label={label} error={errors[`${part}.${key}`]}>
                    {(aria) => (
                      <select
                        {...aria}
                        value={fm[`${part}.${key}`] ?? ""}
                        onChange={(e) => setFm({ ...fm, [`${part}.${key}`]: (e.currentTarget as HTMLSelectElement).value as "" | "0" | "1" | "2" })}
                      >
                        <option value="">—</option>
                        <option value="0">0 cannot</option>
                        <option value="1">1 partly</option>
                        <option value="2">2 fully</option>
                      </select>
                    )}
                  </Field>
                ))}
              </div>
            </fieldset>
          ))
        : null}
      {scale === "arat" ? (
        <TextField id="arat-total" label={`Total (0–${SCALE_LIMITS.aratMax} points)`} inputMode="numeric" size={4} value={total} onInput={setTotal} error={errors.total} />
      ) : null}
      {scale === "box-and-block" ? (
        <div class="row">
          <TextField
            id="bbt-affected"
            label={`Affected hand (blocks in 60 s, 0–${SCALE_LIMITS.blocksMax})`}
            inputMode="numeric"
            size={4}
            value={blocks.affected}
            onInput={(affected) => setBlocks({ ...blocks, affected })}
            error={errors.affected_blocks}
          />
          <TextField
            id="bbt-unaffected"
            label={`Other hand (blocks in 60 s, 0–${SCALE_LIMITS.blocksMax})`}
            inputMode="numeric"
            size={4}
            value={blocks.unaffected}
            onInput={(unaffected) => setBlocks({ ...blocks, unaffected })}
            error={errors.unaffected_blocks}
          />
        </div>
      ) : null}
      {scale === "modified-ashworth" ? (
        <fieldset class={errors.fingers ? "field--invalid" : ""}>
          <legend>Flexors of each finger: 0, 1, 1+, 2, 3, 4 (leave a finger not tested empty)</legend>
          {errors.fingers ? (
            <small class="error" role="alert">
              {errors.fingers}
            </small>
          ) : null}
          <div class="row">
            {FINGERS.map((f) => (
              <Field key={f} id={`mas-${f}`} label={FINGER_LABEL[f]} error={errors[`fingers.${f}`]}>
                {(aria) => (
                  <select {...aria} value={grades[f]} onChange={(e) => setGrades({ ...grades, [f]: (e.currentTarget as HTMLSelectElement).value as "" | MasGrade })}>
                    <option value="">not tested</option>
                    {MAS_GRADES.map((g) => (
                      <option key={g} value={g}>
                        {g}
                      </option>
                    ))}
                  </select>
                )}
              </Field>
            ))}
          </div>
        </fieldset>
      ) : null}
      <TextField id="scale-notes" label="Notes (one line)" value={when.notes} onInput={(notes) => setWhen({ notes })} error={errors.notes} maxLength={SCALE_LIMITS.notesMax} />
      <FormMessage message={form.message} rest={form.rest} />
      <button type="submit" class="primary">
        Enter the {SCALE_TITLE[scale]}
      </button>
    </form>
  );
}
