import { Field, TextField } from "../../components/Field";
import {
  CONTROLLER_NAMES,
  type ControllerForm,
  type FieldErrors,
  HAND_MODEL_CONTROLLERS,
  type HandModelChoice,
} from "../../lib/validation";

const CONTROLLER_LABEL: Record<string, string> = {
  pamdash: "pamdash (default)",
  rbfnno: "RBFNNO (the paper's research controller)",
  rbfnn: "RBFNN (unoptimised)",
  pid: "PID",
  "fuzzy-pid": "Fuzzy PID",
  bpnn: "BP neural-network PID",
  "rbfnno-ff": "RBFNNO with feed-forward",
};

/** The session's form field of a server path under `controller`, or null. */
export function controllerField(path: string): string | null {
  if (path === "controller.nodes") return "nodes";
  if (path === "controller.seed") return "seed";
  if (path === "controller.name") return "controller";
  if (path === "controller.hand_model") return "hand_model";
  return null;
}

/** The controller, the patient's hand model for those that use one, and its settings. */
export function ControllerFields({
  controller,
  set,
  errors,
}: {
  controller: ControllerForm;
  set: (c: ControllerForm) => void;
  errors: FieldErrors;
}) {
  return (
    <>
      <Field id="start-controller" label="Controller" error={errors.controller}>
        {(aria) => (
          <select
            {...aria}
            value={controller.name}
            onChange={(e) => set({ ...controller, name: (e.currentTarget as HTMLSelectElement).value })}
          >
            {CONTROLLER_NAMES.map((n) => (
              <option key={n} value={n}>
                {CONTROLLER_LABEL[n] ?? n}
              </option>
            ))}
          </select>
        )}
      </Field>
      {HAND_MODEL_CONTROLLERS.includes(controller.name) ? (
        <Field id="start-hand-model" label="Patient's hand" error={errors.hand_model}>
          {(aria) => (
            <select
              {...aria}
              value={controller.hand_model ?? ""}
              onChange={(e) =>
                set({ ...controller, hand_model: (e.currentTarget as HTMLSelectElement).value as HandModelChoice })
              }
            >
              <option value="">As the clinic has set it (identify first, unless switched off)</option>
              <option value="identify">Identify it first (13 s of small steps)</option>
              <option value="previous">Start from the hand identified last time</option>
              <option value="nominal">Do not identify (the glove's nominal model)</option>
            </select>
          )}
        </Field>
      ) : null}
      <details class="fold">
        <summary>Controller settings</summary>
        <div class="row">
          <TextField
            id="start-nodes"
            label="RBF hidden nodes"
            value={controller.nodes}
            inputMode="numeric"
            size={4}
            onInput={(v) => set({ ...controller, nodes: v })}
            error={errors.nodes}
            hint="2–50; the paper uses 10"
          />
          <TextField
            id="start-seed"
            label="Seed"
            value={controller.seed}
            inputMode="numeric"
            size={8}
            onInput={(v) => set({ ...controller, seed: v })}
            error={errors.seed}
            hint="k-means++ seeding; the same seed gives the same run"
          />
        </div>
      </details>
    </>
  );
}
