import { degreesInText } from "../../lib/units";
import type { LiveSession } from "../../live/session";
import { VentState } from "./VentState";

/** After a fault: which alarm latched, whether the valves are vented, and the one reset. */
export function FaultPanel({
  live,
  fault,
  busy,
  onReset,
}: {
  live: LiveSession;
  fault: string | null;
  busy: boolean;
  onReset: () => void;
}) {
  return (
    <section class="fault-panel" role="alert" aria-labelledby="fault-title" data-testid="fault-panel">
      <h2 id="fault-title">Faulted: the glove is vented</h2>
      <p data-testid="fault-reason">{fault ? degreesInText(fault) : "a latching safety alarm"}</p>
      <VentState live={live} />
      <p>
        Check the patient and the glove. Resetting is your decision; the session then stays paused until you
        resume it.
      </p>
      <button type="button" class="big primary" disabled={busy} onClick={onReset} data-testid="reset">
        Reset the fault
      </button>
    </section>
  );
}
