import { useNow } from "../../lib/useNow";
import { formatNumber } from "../../lib/units";
import type { LiveSession } from "../../live/session";

/** A chamber below this measured pressure counts as vented, kPa gauge (sensor noise and
 * the residue of a chamber that has just been opened stay below it). */
export const VENTED_KPA = 10;
/** How often the glove indicator is redrawn, ms: as often as the numeric readouts. */
const INDICATOR_MS = 100;

/**
 * The glove's state as seen from the door: vented, pressurised or faulted, from the
 * measured chamber pressures (not from the session's status), with a word and a symbol
 * beside the colour.
 */
export function GloveIndicator({ live, stream, status }: { live: LiveSession; stream: string; status: string }) {
  // Its own clock, at the readouts' rate: on the console's 0.5 s one it said VENTED while
  // the readout beside it already showed a chamber at 32 kPa in a 4 s cycle.
  const now = useNow(stream === "ended" ? null : INDICATOR_MS); // nothing changes once ended
  const m = live.newest;
  const measured = m ? [...m.pressure_a_kpa, ...m.pressure_b_kpa].filter((x): x is number => x !== null) : [];
  const peak = measured.length ? Math.max(...measured) : Number.NaN;
  const age = (now - live.lastSampleAt) / 1000;
  let level: "vented" | "pressurised" | "faulted" | "unknown";
  let word: string;
  let detail: string;
  if (stream === "ended") {
    level = "unknown";
    word = "NOT MEASURED";
    detail = `since the session ended; the server vents the glove at the end${Number.isFinite(peak) ? ` (last reading ${formatNumber(peak, 1, "kPa")})` : ""}`;
  } else if (!m || !Number.isFinite(peak) || age > 1.5) {
    level = "unknown";
    word = "UNKNOWN";
    detail = m ? `no pressure reading for ${age.toFixed(0)} s` : "waiting for the first reading";
  } else if (status === "faulted") {
    level = "faulted";
    word = "FAULTED";
    detail = peak < VENTED_KPA ? `vented: every chamber below ${VENTED_KPA} kPa` : `venting: up to ${formatNumber(peak, 1, "kPa")} still measured`;
  } else if (peak < VENTED_KPA) {
    level = "vented";
    word = "VENTED";
    detail = `every chamber below ${VENTED_KPA} kPa`;
  } else {
    level = "pressurised";
    word = "PRESSURISED";
    detail = `up to ${formatNumber(peak, 1, "kPa")} measured`;
  }
  const symbol = { vented: "○", pressurised: "▲", faulted: "✖", unknown: "?" }[level];
  return (
    <p class={`glove-indicator glove-indicator--${level}`} data-testid="glove-indicator" data-level={level} role="status">
      <span class="glove-indicator-symbol" aria-hidden="true">
        {symbol}
      </span>{" "}
      <strong>Glove {word}</strong> <span class="small">{detail}</span>
    </p>
  );
}
