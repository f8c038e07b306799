/**
 * Mirror mode's source: shown as the server has it. The mirror issue brings the
 * healthy hand's sources (recorded takes, LSL streams, a second glove); a server
 * without them takes a plain string and refuses mirror starts with a 422 that the
 * console shows. So this form reads the server's own OpenAPI schema at run time and
 * offers what exists, instead of compiling in an API that may not be there yet.
 */
import { useEffect, useRef, useState } from "preact/hooks";
import { errorInfo } from "../api/client";
import { getJson, sendRaw } from "../api/raw";
import { DEG_PER_RAD, degreesInText } from "../lib/units";
import { Field, TextField } from "./Field";
import { TakePreview } from "./TakePreview";

export type SourceKind = "text" | "take" | "lsl" | "glove";

export interface MirrorForm {
  kind: SourceKind;
  text: string;
  takeId: string;
  lslName: string;
  stationId: string;
  duration_s: string;
  /** Smoothing of the healthy hand's angles, Hz (its delay is 1/(2π·cutoff)). */
  cutoff_hz: string;
  /** The healthy hand's full flexion, degrees, the same for every finger; "" for the
   * server's default. Live sources only: a take's own range is used for a take. */
  healthy_flexion_deg: string;
}

export const DEFAULT_MIRROR: MirrorForm = {
  kind: "text",
  text: "",
  takeId: "",
  lslName: "",
  stationId: "",
  duration_s: "300",
  cutoff_hz: "4",
  healthy_flexion_deg: "",
};

/** The server's limits for the mirror settings (`MirrorParameters`, `FiveAngles`). */
export const MIRROR_LIMITS = { cutoffHz: { min: 0.5, max: 10 }, healthyFlexionRad: { min: 0, max: 3.5 } } as const;

interface Capabilities {
  kinds: SourceKind[];
  hasDuration: boolean;
  hasSettings: boolean;
  takesPath: boolean;
  sourcesPath: boolean;
}

let capabilities: Promise<Capabilities> | null = null;

/** What the server's schema says mirror mode takes (fetched once per page load). */
export function mirrorCapabilities(): Promise<Capabilities> {
  capabilities ??= getJson("/api/v1/openapi.json").then((schema) => {
    const s = schema as {
      paths?: Record<string, unknown>;
      components?: { schemas?: Record<string, { properties?: Record<string, Record<string, unknown>> }> };
    };
    const props = s.components?.schemas?.MirrorParameters?.properties ?? {};
    const source = props.source ?? {};
    const mapping = (source.discriminator as { mapping?: Record<string, string> } | undefined)?.mapping;
    const known: SourceKind[] = ["take", "lsl", "glove"];
    const kinds = mapping ? known.filter((k) => k in mapping) : ["text" as const];
    return {
      kinds: kinds.length ? kinds : ["text"],
      hasDuration: "duration_s" in props,
      hasSettings: "cutoff_hz" in props && "healthy_flexion_rad" in props,
      takesPath: Boolean(s.paths?.["/api/v1/patients/{patient_id}/takes"]),
      sourcesPath: Boolean(s.paths?.["/api/v1/mirror/sources"]),
    };
  });
  return capabilities;
}

const KIND_LABEL: Record<SourceKind, string> = {
  text: "Source",
  take: "A recorded take of the healthy hand",
  lsl: "A live LSL stream",
  glove: "A second glove on the healthy hand",
};

/** The mirror parameters for the request, or the errors by field. */
export function mirrorParameters(
  f: MirrorForm,
  caps: Capabilities | null,
): { ok: true; value: Record<string, unknown> } | { ok: false; errors: Record<string, string> } {
  const errors: Record<string, string> = {};
  let source: unknown;
  if (f.kind === "text") {
    if (!f.text.trim()) errors.source = "name the healthy hand's source";
    else if (f.text.length > 128) errors.source = "at most 128 characters";
    source = f.text.trim();
  } else if (f.kind === "take") {
    if (!/^\d+$/.test(f.takeId.trim())) errors.source = "choose a take";
    source = { kind: "take", take_id: Number(f.takeId) };
  } else if (f.kind === "lsl") {
    if (!f.lslName.trim()) errors.source = "choose an LSL stream";
    source = { kind: "lsl", name: f.lslName.trim() };
  } else {
    if (!/^\d+$/.test(f.stationId.trim())) errors.source = "choose the healthy hand's station";
    source = { kind: "glove", station_id: Number(f.stationId) };
  }
  const value: Record<string, unknown> = { mode: "mirror", source };
  if (caps?.hasDuration && f.kind !== "take" && f.kind !== "text") {
    const d = Number(f.duration_s.replace(",", "."));
    if (!Number.isFinite(d) || d <= 0 || d > 3600) errors.duration_s = "must be between 0 and 3600 s";
    value.duration_s = d;
  }
  if (caps?.hasSettings) {
    const fc = Number(f.cutoff_hz.replace(",", "."));
    const { cutoffHz, healthyFlexionRad } = MIRROR_LIMITS;
    if (!f.cutoff_hz.trim() || !Number.isFinite(fc) || fc < cutoffHz.min || fc > cutoffHz.max) {
      errors.cutoff_hz = `must be between ${cutoffHz.min} and ${cutoffHz.max} Hz`;
    }
    value.cutoff_hz = fc;
    if (f.healthy_flexion_deg.trim() && f.kind !== "take") {
      const deg = Number(f.healthy_flexion_deg.replace(",", "."));
      const maxDeg = Math.floor(healthyFlexionRad.max * DEG_PER_RAD * 10) / 10;
      if (!Number.isFinite(deg) || deg <= 0 || deg > maxDeg) errors.healthy_flexion_deg = `must be above 0 and at most ${maxDeg.toFixed(1)}°`;
      value.healthy_flexion_rad = Array.from({ length: 5 }, () => deg / DEG_PER_RAD);
    }
  }
  return Object.keys(errors).length ? { ok: false, errors } : { ok: true, value };
}

/** The mirror settings: smoothing and, for live sources, the healthy hand's full flexion. */
export function MirrorSettings({
  form,
  set,
  errors,
  healthySide,
}: {
  form: MirrorForm;
  set: (f: MirrorForm) => void;
  errors: Record<string, string>;
  healthySide: "left" | "right" | null;
}) {
  const fc = Number(form.cutoff_hz.replace(",", "."));
  const delayMs = Number.isFinite(fc) && fc > 0 ? 1000 / (2 * Math.PI * fc) : null;
  return (
    <details class="fold" open={Boolean(errors.cutoff_hz || errors.healthy_flexion_deg)}>
      <summary>Mirror settings</summary>
      {healthySide ? (
        <p class="muted small" data-testid="healthy-side">
          Healthy hand: {healthySide} (the patient's affected side is {healthySide === "left" ? "right" : "left"}).
        </p>
      ) : null}
      <div class="row">
        <TextField
          id="start-cutoff"
          label="Smoothing (Hz)"
          value={form.cutoff_hz}
          inputMode="decimal"
          size={5}
          onInput={(v) => set({ ...form, cutoff_hz: v })}
          error={errors.cutoff_hz}
          hint={`0.5–10 Hz; lower is smoother and later${delayMs !== null ? ` (delay ${delayMs.toFixed(0)} ms)` : ""}`}
        />
        {form.kind !== "take" ? (
          <TextField
            id="start-healthy-flexion"
            label="Healthy hand's full flexion (°)"
            value={form.healthy_flexion_deg}
            inputMode="decimal"
            size={6}
            onInput={(v) => set({ ...form, healthy_flexion_deg: v })}
            error={errors.healthy_flexion_deg}
            hint="scales its movement onto the affected hand's range; empty: a fist (143.2°)"
          />
        ) : (
          <p class="muted small">A take is scaled by its own range.</p>
        )}
      </div>
    </details>
  );
}

interface Take {
  id: number;
  name: string;
  duration_s: number;
  /** What the import found wrong and what it did (gaps filled, units): the server's words. */
  bad?: string[];
  notes?: string[];
}

interface Stream {
  name: string;
  type: string;
  usable: boolean;
}

export function MirrorFields({
  form,
  set,
  errors,
  patientId,
  station,
  stations,
}: {
  form: MirrorForm;
  set: (f: MirrorForm) => void;
  errors: Record<string, string>;
  patientId: number | null;
  /** The station the session runs on: its own glove cannot also be the healthy hand's. */
  station: number;
  /** All stations, for their names. */
  stations: readonly { id: number; name: string }[];
}) {
  const [caps, setCaps] = useState<Capabilities | null>(null);
  const [takes, setTakes] = useState<Take[] | null>(null);
  const [streams, setStreams] = useState<Stream[] | null>(null);
  const [gloves, setGloves] = useState<number[] | null>(null);

  useEffect(() => {
    void mirrorCapabilities()
      .then((c) => {
        setCaps(c);
        if (!c.kinds.includes(form.kind)) set({ ...form, kind: c.kinds[0] ?? "text" });
      })
      .catch(() => setCaps({ kinds: ["text"], hasDuration: false, hasSettings: false, takesPath: false, sourcesPath: false }));
  }, []);

  const loadTakes = () => {
    if (!caps?.takesPath || !patientId) return;
    getJson(`/api/v1/patients/${patientId}/takes`)
      .then((list) =>
        setTakes(
          Array.isArray(list)
            ? list.filter((t): t is Take => typeof t?.id === "number" && typeof t?.name === "string")
            : [],
        ),
      )
      .catch(() => setTakes([]));
  };
  const loadSources = () => {
    if (!caps?.sourcesPath) return;
    getJson("/api/v1/mirror/sources")
      .then((s) => {
        const o = s as { lsl_streams?: unknown; glove_stations?: unknown };
        setStreams(
          Array.isArray(o.lsl_streams)
            ? o.lsl_streams.filter((x): x is Stream => typeof x?.name === "string" && typeof x?.usable === "boolean")
            : [],
        );
        setGloves(
          Array.isArray(o.glove_stations)
            ? o.glove_stations.filter((x): x is number => typeof x === "number" && x !== station)
            : [],
        );
      })
      .catch(() => {
        setStreams([]);
        setGloves([]);
      });
  };
  useEffect(loadTakes, [caps, patientId]);
  useEffect(loadSources, [caps, station]);

  if (!caps) return <p class="muted">Looking up the server's mirror sources…</p>;
  return (
    <>
      {caps.kinds.length > 1 ? (
        <Field id="mirror-kind" label="Where the healthy hand's angles come from">
          {(aria) => (
            <select {...aria} value={form.kind} onChange={(e) => set({ ...form, kind: (e.currentTarget as HTMLSelectElement).value as SourceKind })}>
              {caps.kinds.map((k) => (
                <option key={k} value={k}>
                  {KIND_LABEL[k]}
                </option>
              ))}
            </select>
          )}
        </Field>
      ) : null}
      {form.kind === "text" ? (
        <TextField
          id="start-source"
          label="Healthy hand's source"
          value={form.text}
          onInput={(v) => set({ ...form, text: v })}
          error={errors.source}
          hint="This server has no healthy-hand sources yet (the mirror issue brings them): it refuses mirror sessions and says why."
          maxLength={128}
        />
      ) : null}
      {form.kind === "take" ? (
        takes ? (
          <>
            <Field id="start-source" label="Take" error={errors.source} hint={takes.length ? undefined : "This patient has no recorded takes yet: upload one below."}>
              {(aria) => (
                <select {...aria} value={form.takeId} onChange={(e) => set({ ...form, takeId: (e.currentTarget as HTMLSelectElement).value })}>
                  <option value="">Choose…</option>
                  {takes.map((t) => (
                    <option key={t.id} value={String(t.id)}>
                      {t.name} ({t.duration_s.toFixed(0)} s)
                    </option>
                  ))}
                </select>
              )}
            </Field>
            {patientId ? (
              <TakeManager
                patientId={patientId}
                selected={takes.find((t) => String(t.id) === form.takeId) ?? null}
                onUploaded={(t) => {
                  setTakes([t, ...takes]);
                  set({ ...form, takeId: String(t.id) });
                }}
                onDeleted={(id) => {
                  setTakes(takes.filter((t) => t.id !== id));
                  set({ ...form, takeId: "" });
                }}
              />
            ) : null}
          </>
        ) : (
          <TextField
            id="start-source"
            label="Take number"
            value={form.takeId}
            inputMode="numeric"
            onInput={(v) => set({ ...form, takeId: v })}
            error={errors.source}
            hint={patientId ? undefined : "Choose the patient first: their takes are listed here."}
          />
        )
      ) : null}
      {form.kind === "lsl" ? (
        <LiveChoice
          label="LSL stream"
          error={errors.source}
          hint={
            streams === null
              ? "Looking for LSL streams…"
              : streams.some((x) => x.usable)
                ? "Only streams of 5 angle or 48 marker channels can be used."
                : "No usable LSL stream on the network just now."
          }
          value={form.lslName}
          onChange={(v) => set({ ...form, lslName: v })}
          options={(streams ?? []).map((x) => ({
            key: `${x.name}/${x.type}`,
            value: x.name,
            label: `${x.name} (${x.type})${x.usable ? "" : ": not usable"}`,
            disabled: !x.usable,
          }))}
          onLookAgain={loadSources}
        />
      ) : null}
      {form.kind === "glove" ? (
        <LiveChoice
          label="Station of the healthy hand's glove"
          error={errors.source}
          hint={gloves && gloves.length === 0 ? "No idle station just now." : "Its glove is read for its sensors only."}
          value={form.stationId}
          onChange={(v) => set({ ...form, stationId: v })}
          options={(gloves ?? []).map((id) => ({
            key: String(id),
            value: String(id),
            label: stations.find((s) => s.id === id)?.name ?? `station ${id}`,
          }))}
          onLookAgain={loadSources}
        />
      ) : null}
      {caps.hasDuration && (form.kind === "lsl" || form.kind === "glove") ? (
        <TextField
          id="start-duration"
          label="Duration (s)"
          value={form.duration_s}
          inputMode="decimal"
          size={6}
          onInput={(v) => set({ ...form, duration_s: v })}
          error={errors.duration_s}
        />
      ) : null}
    </>
  );
}

type LiveOption = { key: string; value: string; label: string; disabled?: boolean };

/** A live source to choose (a stream, a station), with a button to look for them again. */
function LiveChoice({
  label,
  hint,
  error,
  value,
  onChange,
  options,
  onLookAgain,
}: {
  label: string;
  hint: string;
  error: string | undefined;
  value: string;
  onChange: (value: string) => void;
  options: LiveOption[];
  onLookAgain: () => void;
}) {
  return (
    <Field id="start-source" label={label} error={error} hint={hint}>
      {(aria) => (
        <span class="row">
          <select {...aria} value={value} onChange={(e) => onChange((e.currentTarget as HTMLSelectElement).value)}>
            <option value="">Choose…</option>
            {options.map((o) => (
              <option key={o.key} value={o.value} disabled={o.disabled}>
                {o.label}
              </option>
            ))}
          </select>
          <button type="button" onClick={onLookAgain}>
            Look again
          </button>
        </span>
      )}
    </Field>
  );
}

/** The upload's `format` field: the server's three formats, or "" to let the file say. */
export const TAKE_FORMATS: { value: "" | "c3d" | "marker-csv" | "angle-csv"; label: string }[] = [
  { value: "", label: "From the file (its extension and header)" },
  { value: "c3d", label: "C3D (markers)" },
  { value: "marker-csv", label: "Marker CSV (x, y, z per marker, mm)" },
  { value: "angle-csv", label: "Angle CSV (five finger angles, rad)" },
];

interface MarkerSet {
  name: string;
  shipped: boolean;
}

/** Upload a take (C3D, marker CSV, angle CSV) for the patient, or delete the chosen one. */
function TakeManager({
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
  const [markerSets, setMarkerSets] = useState<MarkerSet[] | null>(null);
  const [busy, setBusy] = useState(false);
  const [confirmDelete, setConfirmDelete] = useState(false);
  const [message, setMessage] = useState("");
  const [uploaded, setUploaded] = useState<Take | null>(null);
  const [refusal, setRefusal] = useState("");
  const fileInput = useRef<HTMLInputElement>(null);
  useEffect(() => {
    getJson("/api/v1/marker-sets")
      .then((list) =>
        setMarkerSets(Array.isArray(list) ? list.filter((m): m is MarkerSet => typeof m?.name === "string") : []),
      )
      .catch(() => setMarkerSets([]));
  }, []);
  const markers = format !== "angle-csv";

  const upload = async () => {
    if (!file) {
      setRefusal("choose a file first");
      return;
    }
    const body = new FormData();
    body.append("file", file);
    if (name.trim()) body.append("name", name.trim());
    if (format) body.append("format", format);
    if (markers) body.append("marker_set", markerSet);
    setBusy(true);
    setRefusal("");
    setMessage("");
    try {
      const t = (await sendRaw("POST", `/api/v1/patients/${patientId}/takes`, body)) as Take;
      const checks = (t.bad ?? []).length;
      setMessage(
        `Uploaded “${t.name}”: ${t.duration_s.toFixed(1)} s` +
          (checks ? `, with ${checks === 1 ? "one thing" : `${checks} things`} to check before using it (below).` : "."),
      );
      setUploaded(t);
      setFile(null);
      setName("");
      if (fileInput.current) fileInput.current.value = "";
      onUploaded(t);
    } catch (e) {
      setRefusal(errorInfo(e).message);
    } finally {
      setBusy(false);
    }
  };

  const remove = async () => {
    // Asked in the page, never with the browser's confirm(): a native dialog blocks the
    // page, and with it the header's emergency stop and its Escape key.
    if (!selected) return;
    setConfirmDelete(false);
    setBusy(true);
    setRefusal("");
    setMessage("");
    try {
      await sendRaw("DELETE", `/api/v1/takes/${selected.id}`);
      setMessage(`Deleted “${selected.name}”.`);
      setUploaded(null);
      onDeleted(selected.id);
    } catch (e) {
      setRefusal(errorInfo(e).message);
    } finally {
      setBusy(false);
    }
  };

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
        <TextField id="take-name" label="Name (optional)" value={name} onInput={setName} maxLength={128} />
        <Field id="take-format" label="Format">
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
          <Field id="take-marker-set" label="Marker set" hint="the names of the markers in C3D and marker CSV files">
            {(aria) => (
              <select {...aria} value={markerSet} onChange={(e) => setMarkerSet((e.currentTarget as HTMLSelectElement).value)}>
                {(markerSets ?? [{ name: "paper", shipped: true }]).map((m) => (
                  <option key={m.name} value={m.name}>
                    {m.name}
                    {m.shipped ? "" : " (this clinic's)"}
                  </option>
                ))}
              </select>
            )}
          </Field>
        ) : null}
        <button type="button" onClick={() => void upload()} disabled={busy} data-testid="take-upload">
          Upload
        </button>
        {selected && !confirmDelete ? (
          <button type="button" class="danger" onClick={() => setConfirmDelete(true)} disabled={busy} data-testid="take-delete">
            Delete “{selected.name}”
          </button>
        ) : null}
        {selected && confirmDelete ? (
          <span class="confirm" role="group" aria-label="Confirm the deletion">
            Delete the take “{selected.name}” for good?{" "}
            <button type="button" class="danger" onClick={() => void remove()} disabled={busy} data-testid="take-delete-confirm">
              Delete
            </button>{" "}
            <button type="button" onClick={() => setConfirmDelete(false)} data-testid="take-delete-keep">
              Keep it
            </button>
          </span>
        ) : null}
      </div>
      {message ? (
        <p class="muted" role="status" data-testid="take-message">
          {message}
        </p>
      ) : null}
      {uploaded && ((uploaded.bad ?? []).length > 0 || (uploaded.notes ?? []).length > 0) ? (
        <div class="take-report" data-testid="take-report">
          {(uploaded.bad ?? []).length > 0 ? (
            <>
              <p class="small">
                <strong>Check before using it:</strong>
              </p>
              <ul class="small">
                {(uploaded.bad ?? []).map((b) => (
                  <li key={b}>{degreesInText(b)}</li>
                ))}
              </ul>
            </>
          ) : null}
          {(uploaded.notes ?? []).length > 0 ? (
            <>
              <p class="small">What the import did:</p>
              <ul class="small muted">
                {(uploaded.notes ?? []).map((n) => (
                  <li key={n}>{degreesInText(n)}</li>
                ))}
              </ul>
            </>
          ) : null}
        </div>
      ) : null}
      {uploaded ? <TakePreview takeId={uploaded.id} /> : null}
    </fieldset>
  );
}
