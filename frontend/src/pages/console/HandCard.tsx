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

/**
 * Whether this browser draws WebGL on a GPU. Without one (or with its driver blocked) it
 * draws in software, and the 3D hand's frame, which shares this page's thread, then holds
 * the page for seconds at a time: its stop button, its plots and the patient's
 * instructions with it (8 s measured in headless Chromium on 2 cores).
 */
export function drawsOnGpu(): boolean {
  const canvas = document.createElement("canvas");
  const gl = canvas.getContext("webgl", { failIfMajorPerformanceCaveat: true });
  if (gl === null) return false;
  // Chromium's software WebGL (SwiftShader) passes the caveat test: read its name.
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const renderer = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  gl.getExtension("WEBGL_lose_context")?.loseContext();
  return !SOFTWARE_RENDERERS.test(renderer);
}

/** The names software WebGL goes by: Chromium's, Mesa's, Windows'. */
const SOFTWARE_RENDERERS = /swiftshader|llvmpipe|softpipe|software|basic render/i;

/**
 * The station's 3D hand (viser, in its frame), shown or hidden as this browser last chose;
 * until it chooses, shown where the browser draws on a GPU and hidden where it does not.
 */
export function HandCard({ station }: { station: Station }) {
  const [onGpu] = useState(drawsOnGpu);
  const [showHand, setShowHandState] = useState(() => {
    const chosen = localStorage.getItem(HAND_KEY);
    return chosen === null ? onGpu : chosen !== "hidden";
  });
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
        <p class="muted small" data-testid="hand-hidden">
          {onGpu
            ? "Hidden."
            : "Hidden: this browser has no GPU to draw 3D on here, and drawing it in software would hold up this page, its stop button and the patient's instructions, for seconds at a time."}
        </p>
      )}
    </section>
  );
}
