/**
 * Mirror mode's source: a recorded take of the patient's (uploaded here), an LSL stream
 * seen now (only usable ones can be chosen) or an idle station's glove (`GET
 * /mirror/sources`), through the generated client.
 */
import { useEffect, useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import type { LslStream, Station, Take } from "../../api/types";
import { EntityPicker, stationName } from "../EntityPicker";
import { Field, TextField } from "../Field";
import { KIND_LABEL, type MirrorForm, SOURCE_KINDS, type SourceKind } from "./form";
import { TakeManager } from "./TakeManager";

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
  stations: readonly Pick<Station, "id" | "name">[];
}) {
  const [takes, setTakes] = useState<Take[] | null>(null);
  const [streams, setStreams] = useState<LslStream[] | null>(null);
  const [gloves, setGloves] = useState<number[] | null>(null);

  useEffect(() => {
    if (!patientId) return;
    unwrap(api.GET("/api/v1/patients/{patient_id}/takes", { params: { path: { patient_id: patientId } } })).then(
      setTakes,
      () => setTakes([]),
    );
  }, [patientId]);
  const loadSources = () => {
    unwrap(api.GET("/api/v1/mirror/sources")).then(
      (s) => {
        setStreams(s.lsl_streams);
        setGloves(s.glove_stations.filter((id) => id !== station));
      },
      () => {
        setStreams([]);
        setGloves([]);
      },
    );
  };
  useEffect(loadSources, [station]);
  const lookAgain = (
    <button type="button" onClick={loadSources}>
      Look again
    </button>
  );

  return (
    <>
      <Field id="mirror-kind" label="Where the healthy hand's angles come from">
        {(aria) => (
          <select {...aria} value={form.kind} onChange={(e) => set({ ...form, kind: (e.currentTarget as HTMLSelectElement).value as SourceKind })}>
            {SOURCE_KINDS.map((k) => (
              <option key={k} value={k}>
                {KIND_LABEL[k]}
              </option>
            ))}
          </select>
        )}
      </Field>
      {form.kind === "take" ? (
        takes && patientId ? (
          <>
            <EntityPicker
              id="start-source"
              label="Take"
              error={errors.source}
              hint={takes.length ? undefined : "This patient has no recorded takes yet: upload one below."}
              value={form.takeId}
              onChange={(takeId) => set({ ...form, takeId })}
              options={takes}
              name={(t) => `${t.name} (${t.duration_s.toFixed(0)} s)`}
              none="Choose…"
            />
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
        <EntityPicker
          id="start-source"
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
          onChange={(lslName) => set({ ...form, lslName })}
          options={(streams ?? []).map((x, i) => ({ ...x, id: i }))}
          name={(x) => `${x.name} (${x.type})${x.usable ? "" : ": not usable"}`}
          optionValue={(x) => x.name}
          disabled={(x) => !x.usable}
          none="Choose…"
          after={lookAgain}
        />
      ) : null}
      {form.kind === "glove" ? (
        <EntityPicker
          id="start-source"
          label="Station of the healthy hand's glove"
          error={errors.source}
          hint={gloves && gloves.length === 0 ? "No idle station just now." : "Its glove is read for its sensors only."}
          value={form.stationId}
          onChange={(stationId) => set({ ...form, stationId })}
          options={(gloves ?? []).map((id) => ({ id, name: stations.find((s) => s.id === id)?.name ?? `station ${id}` }))}
          name={stationName}
          none="Choose…"
          after={lookAgain}
        />
      ) : null}
      {form.kind === "lsl" || form.kind === "glove" ? (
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
