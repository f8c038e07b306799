import { useRef, useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import type { Take, TakeUpload } from "../../api/types";
import { useAsync } from "../../lib/useAsync";
import { useSubmit } from "../../lib/useSubmit";
import { Field, TextField } from "../Field";
import { TakePreview } from "../TakePreview";
import { TAKE_FORMATS } from "./form";
import { TakeReport } from "./TakeReport";

const UPLOAD_FIELDS = new Set(["file", "name", "format", "marker_set"]);

/** The upload's multipart body. The schema types a file as a string (`format: binary`);
 * what the browser sends is its form data, which openapi-fetch passes on as it is. */
function uploadBody(file: File, fields: Omit<TakeUpload, "file">): TakeUpload {
  const body = new FormData();
  body.append("file", file);
  for (const [key, value] of Object.entries(fields)) if (typeof value === "string") body.append(key, value);
  return body as unknown as TakeUpload;
}

/** Upload a take (C3D, marker CSV, angle CSV) for the patient, or delete the chosen one. */
export function TakeManager({
  patientId,
  selected,
  onUploaded,
  onDeleted,
}: {
  patientId: number;
  selected: Take | null;
  onUploaded: (t: Take) => void;
  onDeleted: (id: number) => void;
}) {
  const [file, setFile] = useState<File | null>(null);
  const [name, setName] = useState("");
  const [format, setFormat] = useState<(typeof TAKE_FORMATS)[number]["value"]>("");
  const [markerSet, setMarkerSet] = useState("paper");
  const markerSets = useAsync(() => unwrap(api.GET("/api/v1/marker-sets")), []);
  const [confirmDelete, setConfirmDelete] = useState(false);
  const [done, setDone] = useState("");
  const [uploaded, setUploaded] = useState<Take | null>(null);
  const form = useSubmit({ field: (p) => (UPLOAD_FIELDS.has(p) ? p : null) });
  const fileInput = useRef<HTMLInputElement>(null);
  const markers = format !== "angle-csv";

  const upload = async () => {
    setDone("");
    if (form.rejected(file ? {} : { file: "choose a file first" }) || !file) return;
    const fields: Omit<TakeUpload, "file"> = {
      ...(name.trim() ? { name: name.trim() } : {}),
      ...(format ? { format } : {}),
      ...(markers ? { marker_set: markerSet } : {}),
    };
    const sent = await form.send(() =>
      unwrap(
        api.POST("/api/v1/patients/{patient_id}/takes", {
          params: { path: { patient_id: patientId } },
          body: uploadBody(file, fields),
        }),
      ),
    );
    if (!sent.ok) return;
    const t = sent.value;
    const checks = t.bad.length;
    setDone(
      `Uploaded “${t.name}”: ${t.duration_s.toFixed(1)} s` +
        (checks ? `, with ${checks === 1 ? "one thing" : `${checks} things`} to check before using it (below).` : "."),
    );
    setUploaded(t);
    setFile(null);
    setName("");
    if (fileInput.current) fileInput.current.value = "";
    onUploaded(t);
  };

  const remove = async () => {
    // Asked in the page, never with the browser's confirm(): a native dialog blocks the
    // page, and with it the header's emergency stop and its Escape key.
    if (!selected) return;
    setConfirmDelete(false);
    setDone("");
    const sent = await form.send(() =>
      unwrap(api.DELETE("/api/v1/takes/{take_id}", { params: { path: { take_id: selected.id } } })),
    );
    if (!sent.ok) return;
    setDone(`Deleted “${selected.name}”.`);
    setUploaded(null);
    onDeleted(selected.id);
  };

  const refusal = form.errors.file ?? [form.message, ...form.rest].filter(Boolean).join(" ");
  return (
    <fieldset class="takes" data-testid="take-manager">
      <legend>The patient's takes</legend>
      <div class="row">
        <Field id="take-file" label="Upload a take (C3D, marker CSV or angle CSV, at most 50 MB)" error={refusal || undefined}>
          {(aria) => (
            <input
              {...aria}
              ref={fileInput}
              type="file"
              accept=".c3d,.csv,text/csv"
              onChange={(e) => setFile((e.currentTarget as HTMLInputElement).files?.[0] ?? null)}
            />
          )}
        </Field>
        <TextField id="take-name" label="Name (optional)" value={name} onInput={setName} maxLength={128} error={form.errors.name} />
        <Field id="take-format" label="Format" error={form.errors.format}>
          {(aria) => (
            <select {...aria} value={format} onChange={(e) => setFormat((e.currentTarget as HTMLSelectElement).value as typeof format)}>
              {TAKE_FORMATS.map((f) => (
                <option key={f.value} value={f.value}>
                  {f.label}
                </option>
              ))}
            </select>
          )}
        </Field>
        {markers ? (
          <Field
            id="take-marker-set"
            label="Marker set"
            hint="the names of the markers in C3D and marker CSV files"
            error={form.errors.marker_set}
          >
            {(aria) => (
              <select {...aria} value={markerSet} onChange={(e) => setMarkerSet((e.currentTarget as HTMLSelectElement).value)}>
                {(markerSets.data ?? [{ name: "paper", shipped: true }]).map((m) => (
                  <option key={m.name} value={m.name}>
                    {m.name}
                    {m.shipped ? "" : " (this clinic's)"}
                  </option>
                ))}
              </select>
            )}
          </Field>
        ) : null}
        <button type="button" onClick={() => void upload()} disabled={form.busy} data-testid="take-upload">
          Upload
        </button>
        {selected && !confirmDelete ? (
          <button type="button" class="danger" onClick={() => setConfirmDelete(true)} disabled={form.busy} data-testid="take-delete">
            Delete “{selected.name}”
          </button>
        ) : null}
        {selected && confirmDelete ? (
          <span class="confirm" role="group" aria-label="Confirm the deletion">
            Delete the take “{selected.name}” for good?{" "}
            <button type="button" class="danger" onClick={() => void remove()} disabled={form.busy} data-testid="take-delete-confirm">
              Delete
            </button>{" "}
            <button type="button" onClick={() => setConfirmDelete(false)} data-testid="take-delete-keep">
              Keep it
            </button>
          </span>
        ) : null}
      </div>
      {done ? (
        <p class="muted" role="status" data-testid="take-message">
          {done}
        </p>
      ) : null}
      {uploaded ? <TakeReport take={uploaded} /> : null}
      {uploaded ? <TakePreview takeId={uploaded.id} /> : null}
    </fieldset>
  );
}
