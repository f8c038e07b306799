/**
 * Active training's biofeedback (docs/active.md): per trained finger, the target and the
 * patient's own movement as large bars a patient reads from a bed, the cue of the phase,
 * the count of successful repetitions, and the assistance level per repetition plotted
 * as the session goes.
 *
 * The bars follow the newest sample at display rate (requestAnimationFrame, the DOM
 * touched directly): the page itself re-renders only when the phase or the counts change.
 */
import { useEffect, useRef } from "preact/hooks";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { DEG_PER_RAD } from "../lib/units";
import type { ActiveState, RepetitionMessage } from "../live/messages";
import { type LiveSession, meanAssistance } from "../live/session";

/** What the patient is asked to do in each phase. */
export const CUE: Record<string, string> = {
  baseline: "Relax your hand: measuring your rest",
  waiting: "Close your hand",
  moving: "Close your hand",
  holding: "Hold the grasp",
  releasing: "Open your hand",
  done: "Well done: all repetitions are over",
};

/** The bar scale's top, degrees: the target plus room to show going past it. */
export function scaleTopDeg(targetRad: (number | null)[]): number {
  const top = Math.max(0, ...targetRad.map((t) => (t === null ? 0 : t * DEG_PER_RAD)));
  return Math.max(30, Math.ceil((top * 1.25) / 10) * 10);
}

function AssistancePlot({ reps }: { reps: RepetitionMessage[] }) {
  const w = 320;
  const h = 90;
  const points = reps
    .map((r) => [r.repetition, meanAssistance(r)] as const)
    .filter((p): p is readonly [number, number] => p[1] !== null);
  const n = Math.max(2, ...points.map((p) => p[0]));
  const x = (k: number) => 40 + ((k - 1) / (n - 1)) * (w - 48);
  const y = (a: number) => 8 + (1 - a) * (h - 24);
  return (
    <svg class="assist-plot" viewBox={`0 0 ${w} ${h}`} role="img" aria-label="Assistance level per repetition" data-testid="assist-plot">
      <line x1="40" y1={y(1)} x2={w - 8} y2={y(1)} class="grid" />
      <line x1="40" y1={y(0)} x2={w - 8} y2={y(0)} class="grid" />
      <text x="2" y={y(1) + 4} class="tick">100%</text>
      <text x="2" y={y(0) + 4} class="tick">0</text>
      <text x={w / 2} y={h - 2} class="tick" text-anchor="middle">repetition</text>
      <polyline points={points.map(([k, a]) => `${x(k)},${y(a)}`).join(" ")} class="line" />
      {points.map(([k, a]) => (
        <circle key={k} cx={x(k)} cy={y(a)} r="3" class="dot">
          <title>{`repetition ${k}: ${Math.round(a * 100)} %`}</title>
        </circle>
      ))}
    </svg>
  );
}

export function ActiveFeedback({
  live,
  active,
  reps,
  planned,
}: {
  live: LiveSession;
  active: ActiveState;
  reps: RepetitionMessage[];
  planned: number | null;
}) {
  const trained = FINGERS.map((_, i) => (active.target_rad[i] ?? 0) > 0);
  const topDeg = scaleTopDeg(active.target_rad);
  const fills = useRef<(HTMLDivElement | null)[]>([]);
  const values = useRef<(HTMLSpanElement | null)[]>([]);
  useEffect(() => {
    let frame = 0;
    let seen = -1;
    const draw = () => {
      if (live.version !== seen) {
        seen = live.version;
        const m = live.newest?.measured_rad ?? [];
        FINGERS.forEach((_, i) => {
          const deg = (m[i] ?? 0) * DEG_PER_RAD;
          const fill = fills.current[i];
          if (fill) fill.style.height = `${Math.max(0, Math.min(100, (deg / topDeg) * 100))}%`;
          const v = values.current[i];
          if (v) v.textContent = m[i] === null || m[i] === undefined ? "–" : `${deg.toFixed(0)}°`;
        });
      }
      frame = requestAnimationFrame(draw);
    };
    frame = requestAnimationFrame(draw);
    return () => cancelAnimationFrame(frame);
  }, [live, topDeg]);
  return (
    <section class="card active-feedback" aria-labelledby="active-title" data-testid="active-feedback" data-phase={active.phase}>
      <div class="section-head">
        <h2 id="active-title">Active training</h2>
        <p class="reps-count" data-testid="active-successes">
          <strong>{active.successes}</strong> reached
          <span class="muted">
            {" "}
            of {active.repetitions}
            {planned ? ` (${planned} planned)` : ""}
          </span>
        </p>
      </div>
      <p class="cue" data-testid="active-cue" aria-live="polite">
        {CUE[active.phase] ?? active.phase}
        {active.emg_ratio !== null ? <span class="muted small"> · EMG {active.emg_ratio.toFixed(1)}× rest</span> : null}
      </p>
      <div class="bars">
        {FINGERS.map((f, i) =>
          trained[i] ? (
            <div class="bar-col" key={f} data-testid={`bar-${f}`}>
              <div class="bar-track" aria-hidden="true">
                <div class="bar-target" style={{ bottom: `${(((active.target_rad[i] ?? 0) * DEG_PER_RAD) / topDeg) * 100}%` }} />
                <div class="bar-fill" ref={(el) => {
                    fills.current[i] = el;
                  }} />
              </div>
              <span class="bar-value" ref={(el) => {
                  values.current[i] = el;
                }}>
                –
              </span>
              <span class="bar-label">{FINGER_LABEL[f]}</span>
              <span class="muted small">
                target {((active.target_rad[i] ?? 0) * DEG_PER_RAD).toFixed(0)}° · help {Math.round((active.level[i] ?? 0) * 100)}%
              </span>
            </div>
          ) : null,
        )}
      </div>
      <h3 class="small">Assistance per repetition</h3>
      {reps.length ? <AssistancePlot reps={reps} /> : <p class="muted small">No repetition scored yet.</p>}
    </section>
  );
}
