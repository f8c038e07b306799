import { useState } from "preact/hooks";
import type { Station } from "../../api/types";
import { ESTOP_KEY } from "../../components/EStop";

const HAND_KEY = "pamdash.hand";

/**
 * Keys pressed while the 3D hand has the focus go to its frame, not to this page: pass
 * Escape on, so the emergency stop's key works there too. The frame is served by this
 * server (the API's proxy), so the page may listen in it.
 */
function forwardEscape(frame: HTMLIFrameElement): void {
  const inner = frame.contentWindow;
  if (!inner) return;
  try {
    inner.addEventListener(
      "keydown",
      (e: KeyboardEvent) => {
        if (e.key === ESTOP_KEY && !e.repeat) window.dispatchEvent(new KeyboardEvent("keydown", { key: ESTOP_KEY }));
      },
      { capture: true },
    );
  } catch {
    /* another origin: nothing to listen to (the header's button still works) */
  }
}

/** The station's 3D hand (viser, in its frame), shown or hidden as this browser last chose. */
export function HandCard({ station }: { station: Station }) {
  const [showHand, setShowHandState] = useState(() => localStorage.getItem(HAND_KEY) !== "hidden");
  const setShowHand = (on: boolean) => {
    localStorage.setItem(HAND_KEY, on ? "shown" : "hidden");
    setShowHandState(on);
  };
  return (
    <section class="card hand" aria-labelledby="hand-title">
      <div class="section-head">
        <h2 id="hand-title">3D hand</h2>
        <button type="button" class="small" onClick={() => setShowHand(!showHand)} aria-pressed={!showHand}>
          {showHand ? "Hide" : "Show"}
        </button>
      </div>
      {showHand ? (
        <>
          <p class="muted small">Measured pose solid, desired pose as a ghost.</p>
          <iframe
            src={station.hand_view_path}
            onLoad={(e) => forwardEscape(e.currentTarget as HTMLIFrameElement)}
            title={`3D hand of ${station.name}: measured pose, desired as a ghost`}
            class="hand-frame"
            data-testid="hand-frame"
          />
        </>
      ) : (
        <p class="muted small">Hidden (it draws in software on a machine without a GPU).</p>
      )}
    </section>
  );
}
