/**
 * Per finger: desired vs measured angle and the error over the last 30 s, and both
 * chamber pressures; with the current values as numbers.
 *
 * The plots do not go through Preact's rendering: one requestAnimationFrame loop
 * copies the ring's newest samples into reused arrays and redraws each uPlot chart
 * when a sample has arrived since the last frame, so drawing costs nothing while
 * nothing arrives and never more than one redraw per chart and frame.
 */
import { useEffect, useRef } from "preact/hooks";
import uPlot from "uplot";
import { FINGERS, FINGER_LABEL, type Finger } from "../lib/fingers";
import { DEG_PER_RAD, formatDeg, formatNumber } from "../lib/units";
import { channelOf, type LiveSession, WINDOW_S } from "../live/session";
import { COLORS } from "./Chart";

const ANGLE_H = 130;
const PRESSURE_H = 100;
/** Every live line 1 CSS px wide: at one device pixel, a browser drawing canvases without
 * a GPU strokes it as a hairline, its fast path. Wider lines (2 px, 1.5 px) on a real
 * session's noisy data fill the page's main thread: 34–40 frames/s against 60 at 1 px
 * (docs/performance.md). Desired stays dashed. */
const LINE_W = 1;

/** The benchmark turns this on (benchmarks/bench_frontend.py) to time each frame. */
declare global {
  interface Window {
    __PAMDASH_PERF__?: boolean;
    __pamdashPerf?: { frames: number; draws: number; lagMax: number; lag: number[] };
    __pamdashLive?: LiveSession;
  }
}

function windowRange(_u: uPlot, _min: number, max: number): uPlot.Range.MinMax {
  const hi = Number.isFinite(max) ? max : WINDOW_S;
  return [Math.max(0, hi - WINDOW_S), Math.max(hi, WINDOW_S)];
}

function angleOptions(width: number, label: string, peakDeg: number, desired: string): uPlot.Options {
  return {
    width,
    height: ANGLE_H,
    legend: { show: false },
    cursor: { show: false },
    scales: {
      x: { time: false, range: windowRange },
      y: { range: (_u, min, max) => [Math.min(min, -10), Math.max(max, peakDeg + 10)] },
    },
    axes: [
      { size: 28, values: (_u, ticks) => ticks.map((t) => `${t.toFixed(0)} s`) },
      { size: 42, label: undefined, values: (_u, ticks) => ticks.map((t) => `${t.toFixed(0)}°`) },
    ],
    series: [
      { label: "t" },
      { label: `${label} ${desired}`, stroke: COLORS.desired, width: LINE_W, dash: [6, 4] },
      { label: `${label} measured`, stroke: COLORS.measured, width: LINE_W },
      { label: `${label} error`, stroke: COLORS.error, width: LINE_W },
    ],
  };
}

function pressureOptions(width: number, label: string): uPlot.Options {
  return {
    width,
    height: PRESSURE_H,
    legend: { show: false },
    cursor: { show: false },
    scales: {
      x: { time: false, range: windowRange },
      y: { range: (_u, min, max) => [Math.min(min, 0), Math.max(max, 40)] },
    },
    axes: [
      { size: 28, values: (_u, ticks) => ticks.map((t) => `${t.toFixed(0)} s`) },
      { size: 64, values: (_u, ticks) => ticks.map((t) => `${t.toFixed(0)} kPa`) },
    ],
    series: [
      { label: "t" },
      { label: `${label} chamber A (flex)`, stroke: COLORS.pressureA, width: LINE_W },
      { label: `${label} chamber B (extend)`, stroke: COLORS.pressureB, width: LINE_W },
    ],
  };
}

interface FingerPlot {
  finger: number;
  angle: uPlot;
  pressure: uPlot;
  angleData: [number[], (number | null)[], (number | null)[], (number | null)[]];
  pressureData: [number[], (number | null)[], (number | null)[]];
  readouts: Record<"desired" | "measured" | "error" | "pa" | "pb" | "ca" | "cb", HTMLElement | null>;
}

export function LivePlots({
  live,
  driven,
  peakRad,
  desiredLabel = "desired",
}: {
  live: LiveSession;
  driven: Finger[];
  peakRad: number;
  /** What the desired angle is: in mirror mode, the mapped healthy hand. */
  desiredLabel?: string;
}) {
  const root = useRef<HTMLDivElement>(null);

  useEffect(() => {
    const el = root.current;
    if (!el) return;
    const peakDeg = peakRad * DEG_PER_RAD;
    const xs: number[] = [];
    const plots: FingerPlot[] = FINGERS.map((name, f) => {
      const card = el.querySelector<HTMLElement>(`[data-finger="${name}"]`) as HTMLElement;
      const angleBox = card.querySelector<HTMLElement>(".plot-angle") as HTMLElement;
      const pressureBox = card.querySelector<HTMLElement>(".plot-pressure") as HTMLElement;
      const w = Math.max(angleBox.clientWidth, 220);
      const angleData: FingerPlot["angleData"] = [xs, [], [], []];
      const pressureData: FingerPlot["pressureData"] = [xs, [], []];
      const q = (k: string) => card.querySelector<HTMLElement>(`[data-readout="${k}"]`);
      return {
        finger: f,
        angle: new uPlot(angleOptions(w, FINGER_LABEL[name], peakDeg, desiredLabel), angleData, angleBox),
        pressure: new uPlot(pressureOptions(w, FINGER_LABEL[name]), pressureData, pressureBox),
        angleData,
        pressureData,
        readouts: {
          desired: q("desired"),
          measured: q("measured"),
          error: q("error"),
          pa: q("pa"),
          pb: q("pb"),
          ca: q("ca"),
          cb: q("cb"),
        },
      };
    });
    const ro = new ResizeObserver(() => {
      for (const p of plots) {
        const w = Math.max((p.angle.root.parentElement as HTMLElement).clientWidth, 220);
        p.angle.setSize({ width: w, height: ANGLE_H });
        p.pressure.setSize({ width: w, height: PRESSURE_H });
      }
    });
    ro.observe(el);

    const perf = window.__PAMDASH_PERF__ === true;
    if (perf) {
      window.__pamdashPerf = { frames: 0, draws: 0, lagMax: 0, lag: [] };
      window.__pamdashLive = live;
    }
    let drawn = -1;
    let frame = 0;
    let readoutsAt = Number.NEGATIVE_INFINITY;
    const draw = () => {
      frame = requestAnimationFrame(draw);
      const stat = perf ? window.__pamdashPerf : undefined;
      if (stat) stat.frames++;
      if (live.version === drawn) return;
      const t0 = performance.now();
      drawn = live.version;
      const ring = live.ring;
      ring.copyTimes(xs);
      for (const p of plots) {
        const f = p.finger;
        ring.copyChannel(channelOf(0, f), p.angleData[1], DEG_PER_RAD);
        ring.copyChannel(channelOf(1, f), p.angleData[2], DEG_PER_RAD);
        ring.copyChannel(channelOf(2, f), p.angleData[3], DEG_PER_RAD);
        ring.copyChannel(channelOf(3, f), p.pressureData[1]);
        ring.copyChannel(channelOf(4, f), p.pressureData[2]);
        // batch(): draw now, not in a microtask, so the frame's cost is measured here.
        p.angle.batch(() => p.angle.setData(p.angleData));
        p.pressure.batch(() => p.pressure.setData(p.pressureData));
        const m = live.newest;
        // Numbers are read, not watched: 10 updates a second is plenty, and each costs a layout.
        if (m && t0 - readoutsAt >= 100) {
          const r = p.readouts;
          if (r.desired) r.desired.textContent = formatDeg(m.desired_rad[f]);
          if (r.measured) r.measured.textContent = formatDeg(m.measured_rad[f]);
          if (r.error) r.error.textContent = formatDeg(m.error_rad[f]);
          if (r.pa) r.pa.textContent = formatNumber(m.pressure_a_kpa[f], 1, "kPa");
          if (r.pb) r.pb.textContent = formatNumber(m.pressure_b_kpa[f], 1, "kPa");
          if (r.ca) r.ca.textContent = formatNumber(m.command_a_kpa[f], 1, "kPa");
          if (r.cb) r.cb.textContent = formatNumber(m.command_b_kpa[f], 1, "kPa");
        }
      }
      if (t0 - readoutsAt >= 100) readoutsAt = t0;
      el.dataset.drawnSequence = String(live.lastSequence);
      el.dataset.drawnSamples = String(ring.length);
      if (stat) {
        stat.draws++;
        performance.measure("pamdash:draw", { start: t0, end: performance.now() });
        // How long the newest sample waited to be drawn, ms.
        const lag = performance.now() - live.lastSampleAt;
        stat.lag.push(lag);
        if (lag > stat.lagMax) stat.lagMax = lag;
      }
    };
    frame = requestAnimationFrame(draw);
    return () => {
      cancelAnimationFrame(frame);
      ro.disconnect();
      for (const p of plots) {
        p.angle.destroy();
        p.pressure.destroy();
      }
    };
  }, [live, peakRad, desiredLabel]);

  return (
    <div class="live-plots" ref={root} data-testid="live-plots">
      {FINGERS.map((name) => {
        const on = driven.includes(name);
        return (
          <section
            key={name}
            class={`finger-card${on ? "" : " finger-card--rest"}`}
            data-finger={name}
            aria-label={`${FINGER_LABEL[name]} finger`}
          >
            <header>
              <h3>
                {FINGER_LABEL[name]}
                {on ? null : <span class="muted"> (not driven)</span>}
              </h3>
              <dl class="readouts">
                <div>
                  <dt>
                    <span class="swatch swatch--desired" aria-hidden="true" /> {desiredLabel}
                  </dt>
                  <dd data-readout="desired" data-testid={`desired-${name}`}>—</dd>
                </div>
                <div>
                  <dt>
                    <span class="swatch swatch--measured" aria-hidden="true" /> measured
                  </dt>
                  <dd data-readout="measured" data-testid={`measured-${name}`}>—</dd>
                </div>
                <div>
                  <dt>
                    <span class="swatch swatch--error" aria-hidden="true" /> error
                  </dt>
                  <dd data-readout="error" data-testid={`error-${name}`}>—</dd>
                </div>
                <div>
                  <dt title="Pressure measured in chamber A, which flexes the finger (kPa gauge)">
                    <span class="swatch swatch--pa" aria-hidden="true" /> A (flex)
                  </dt>
                  <dd data-readout="pa" data-testid={`pressure-a-${name}`}>—</dd>
                </div>
                <div>
                  <dt title="Pressure measured in chamber B, which extends the finger (kPa gauge)">
                    <span class="swatch swatch--pb" aria-hidden="true" /> B (extend)
                  </dt>
                  <dd data-readout="pb" data-testid={`pressure-b-${name}`}>—</dd>
                </div>
                <div class="readouts-cmd" title="What the controller commands the valves, after the safety supervisor">
                  <dt>valves A / B</dt>
                  <dd>
                    <span data-readout="ca" data-testid={`command-a-${name}`}>—</span> /{" "}
                    <span data-readout="cb" data-testid={`command-b-${name}`}>—</span>
                  </dd>
                </div>
              </dl>
            </header>
            <div class="plot-angle" role="img" aria-label={`${FINGER_LABEL[name]}: desired and measured angle and error, degrees, last 30 s`} />
            <div class="plot-pressure" role="img" aria-label={`${FINGER_LABEL[name]}: chamber pressures A and B, kPa, last 30 s`} />
          </section>
        );
      })}
    </div>
  );
}
