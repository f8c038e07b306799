/**
 * The patient's hand the controller started from (docs/control.md, "Fitted to each
 * patient"): per finger the identified stiffness and hysteresis, or why a finger was not
 * determined, and where the model came from (this session's start, or an earlier one).
 */
import type { components } from "../api/schema";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { formatDeg, formatNumber } from "../lib/units";

type HandModel = components["schemas"]["HandModelOut"];

export function HandModelTable({ hand }: { hand: HandModel | null | undefined }) {
  if (!hand) {
    return <p class="muted">Not identified: the controller used the glove's nominal model.</p>;
  }
  const origin = hand.source === "identified" ? "identified at this session's start (13 s)" : `from ${hand.source}`;
  return (
    <table class="table" data-testid="hand-model">
      <caption>The hand, {origin}</caption>
      <thead>
        <tr>
          <th scope="col">Finger</th>
          <th scope="col" class="num">Stiffness (N·m/rad)</th>
          <th scope="col" class="num">Hysteresis (N·m)</th>
          <th scope="col" class="num">Moved</th>
          <th scope="col" class="num">Fit residual</th>
        </tr>
      </thead>
      <tbody>
        {FINGERS.map((f) => {
          const row = hand.fingers[f];
          if (!row) return null;
          return (
            <tr key={f}>
              <th scope="row">{FINGER_LABEL[f]}</th>
              {row.determined ? (
                <>
                  <td class="num">{formatNumber(row.flexion_stiffness_n_m_rad, 4)}</td>
                  <td class="num">{formatNumber(row.hysteresis_n_m, 4)}</td>
                </>
              ) : (
                <td colSpan={2}>not determined: {row.note}</td>
              )}
              <td class="num">{row.moved_rad === null ? "—" : formatDeg(row.moved_rad)}</td>
              <td class="num">{row.residual_rad === null ? "—" : formatDeg(row.residual_rad)}</td>
            </tr>
          );
        })}
      </tbody>
    </table>
  );
}
