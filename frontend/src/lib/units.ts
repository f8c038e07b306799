/**
 * Units. The API speaks radians and kPa (the field names say so); clinicians read
 * degrees, as the paper's Table 2 does. Every conversion goes through here.
 */

export const DEG_PER_RAD = 180 / Math.PI;

/** rad → degrees; `null` (a missing reading) and non-finite values stay `null`. */
export function radToDeg(rad: number | null | undefined): number | null {
  if (rad === null || rad === undefined || !Number.isFinite(rad)) return null;
  return rad * DEG_PER_RAD;
}

/** degrees → rad; `null` for anything that is not a finite number. */
export function degToRad(deg: number | null | undefined): number | null {
  if (deg === null || deg === undefined || !Number.isFinite(deg)) return null;
  return deg / DEG_PER_RAD;
}

/** "12.3°", or an em dash for a missing value. */
export function formatDeg(rad: number | null | undefined, digits = 1): string {
  const deg = radToDeg(rad);
  return deg === null ? "—" : `${formatNumber(deg, digits)}°`;
}

/** A number with fixed digits and a unit, or an em dash. */
export function formatNumber(
  value: number | null | undefined,
  digits = 1,
  unit = "",
): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return "—";
  // -0.0 reads as a sign error to a clinician; show 0.0.
  const text = (Math.abs(value) < 0.5 * 10 ** -digits ? 0 : value).toFixed(digits);
  return unit ? `${text} ${unit}` : text;
}

/** Degrees rounded down to `digits` decimals: a limit shown is never above the real one. */
export function floorDeg(rad: number, digits = 1): number {
  const f = 10 ** digits;
  // The small epsilon keeps 90.0000000001 from flooring a limit of exactly 90° to 89.9.
  return Math.floor(rad * DEG_PER_RAD * f + 1e-9) / f;
}

// A number (optionally signed, with decimals) followed by "rad", as the server writes
// angles in its sentences ("ring: 1.554 rad is beyond the range plus margin"), and the
// degrees it may add itself ("1.200 rad (68.8°)"), which would otherwise show twice.
const RAD_IN_TEXT = /(-?\d+(?:\.\d+)?) ?rad\b(?: \(-?\d+(?:\.\d+)?°\))?/g;

/**
 * The server's sentences in degrees: every "1.554 rad" becomes "89.0°" (one decimal).
 * The API keeps radians, which machines read; a person reads the page.
 */
export function degreesInText(text: string): string {
  return text.replace(RAD_IN_TEXT, (_match, value: string) => formatDeg(Number(value)));
}
