import { formatNumber } from "../../lib/units";
import type { LiveSession } from "../../live/session";

/** After a fault: are the valves really closed? From the newest sample's commands. */
export function VentState({ live }: { live: LiveSession }) {
  const m = live.newest;
  if (!m) return null;
  const commands = [...m.command_a_kpa, ...m.command_b_kpa].filter((x): x is number => x !== null);
  const highest = commands.length ? Math.max(...commands.map(Math.abs)) : Number.NaN;
  const measured = [...m.pressure_a_kpa, ...m.pressure_b_kpa].filter((x): x is number => x !== null);
  const peak = measured.length ? Math.max(...measured) : Number.NaN;
  return (
    <p data-testid="vent-state">
      {highest === 0
        ? "Every valve is commanded to 0 kPa (vented)"
        : `Highest valve command: ${formatNumber(highest, 1, "kPa")}`}
      {Number.isFinite(peak) ? `; highest measured chamber pressure ${formatNumber(peak, 1, "kPa")}.` : "."}
    </p>
  );
}
