import type { LiveSession } from "../../live/session";

/** While the controller identifies the patient's hand: how far it is. */
export function IdentifyingState({ live }: { live: LiveSession }) {
  const p = live.newest?.identifying;
  if (p === null || p === undefined) return null;
  return (
    <p class="banner" role="status" data-testid="identifying">
      Identifying the patient's hand before tracking: small pressure steps, {Math.round(p * 100)} % done. The
      prescribed movement starts after.
    </p>
  );
}
