/**
 * Mirror mode's form: where the healthy hand's angles come from (a recorded take, a live
 * LSL stream, a second glove) and the mirror settings, as the generated API types have
 * them (`MirrorParameters`); the request's parameters, checked before sending.
 */
import type { MirrorParameters, MirrorSource, TakeUpload } from "../../api/types";
import { DEG_PER_RAD } from "../../lib/units";
import type { Checked, FieldErrors } from "../../lib/validation";

export type SourceKind = MirrorSource["kind"];

/** Every kind of source the API takes (`tests/validation.test.ts` checks the list against
 * the schema's discriminator). */
export const SOURCE_KINDS = ["take", "lsl", "glove"] as const satisfies readonly SourceKind[];

export const KIND_LABEL: Record<SourceKind, string> = {
  take: "A recorded take of the healthy hand",
  lsl: "A live LSL stream",
  glove: "A second glove on the healthy hand",
};

export interface MirrorForm {
  kind: SourceKind;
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
  kind: "take",
  takeId: "",
  lslName: "",
  stationId: "",
  duration_s: "300",
  cutoff_hz: "4",
  healthy_flexion_deg: "",
};

/** The server's limits for the mirror settings (`MirrorParameters`, `FiveAngles`). */
export const MIRROR_LIMITS = { cutoffHz: { min: 0.5, max: 10 }, healthyFlexionRad: { min: 0, max: 3.5 } } as const;

/** The upload's `format` field: the server's three formats, or "" to let the file say. */
export const TAKE_FORMATS: { value: "" | NonNullable<TakeUpload["format"]>; label: string }[] = [
  { value: "", label: "From the file (its extension and header)" },
  { value: "c3d", label: "C3D (markers)" },
  { value: "marker-csv", label: "Marker CSV (x, y, z per marker, mm)" },
  { value: "angle-csv", label: "Angle CSV (five finger angles, rad)" },
];

function source(f: MirrorForm, errors: FieldErrors): MirrorSource {
  if (f.kind === "take") {
    if (!/^\d+$/.test(f.takeId.trim())) errors.source = "choose a take";
    return { kind: "take", take_id: Number(f.takeId) };
  }
  if (f.kind === "lsl") {
    if (!f.lslName.trim()) errors.source = "choose an LSL stream";
    return { kind: "lsl", name: f.lslName.trim() };
  }
  if (!/^\d+$/.test(f.stationId.trim())) errors.source = "choose the healthy hand's station";
  return { kind: "glove", station_id: Number(f.stationId) };
}

/** The mirror parameters for the request, or the errors by field. */
export function mirrorParameters(f: MirrorForm): Checked<MirrorParameters> {
  const errors: FieldErrors = {};
  const value: MirrorParameters = { mode: "mirror", source: source(f, errors) };
  if (f.kind !== "take") {
    const d = Number(f.duration_s.replace(",", "."));
    if (!Number.isFinite(d) || d <= 0 || d > 3600) errors.duration_s = "must be between 0 and 3600 s";
    value.duration_s = d;
  }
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
  return Object.keys(errors).length ? { ok: false, errors } : { ok: true, value };
}
