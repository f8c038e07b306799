/** Why a session was stopped early, as a clinician records it; the server keeps it as
 * the session's end reason (at most 500 characters). */
export const STOP_REASONS = [
  "patient asked to stop",
  "pain",
  "fatigue",
  "spasticity or cramp",
  "glove fit or equipment",
  "time (planned end)",
  "other",
] as const;
export const STOP_DETAIL_MAX = 400;

/** The end reason sent: the reason chosen, and the details typed (cut to their limit). */
export function stopReason(why: string, detail: string): string {
  const d = detail.trim().slice(0, STOP_DETAIL_MAX);
  return `${why}${d ? ` (${d})` : ""}`;
}
