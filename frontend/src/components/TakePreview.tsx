/**
 * A take's angles after its upload, one small chart per finger (degrees over seconds):
 * whether the healthy hand moved as expected, and where the import left a gap, before a
 * session plays it. The server thins the take for this (GET /takes/{id}).
 */
import type uPlot from "uplot";
import { api, unwrap } from "../api/client";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { radToDeg } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { COLORS, Chart } from "./Chart";

function fingerOptions(i: number): Omit<uPlot.Options, "width" | "height"> {
  return {
    scales: { x: { time: false } },
    legend: { show: false },
    axes: [
      { values: (_u, ticks) => ticks.map((v) => `${v.toFixed(0)} s`) },
      { values: (_u, ticks) => ticks.map((v) => `${v.toFixed(0)}°`), size: 48 },
    ],
    series: [{}, { label: "angle", stroke: COLORS.fingers[i] ?? COLORS.measured, width: 1.5 }],
  };
}

export function TakePreview({ takeId }: { takeId: number }) {
  const take = useAsync(
    () => unwrap(api.GET("/api/v1/takes/{take_id}", { params: { path: { take_id: takeId } } })),
    [takeId],
  );
  if (take.error) return <p class="error" role="alert">{take.error}</p>;
  const t = take.data;
  if (!t) return <p class="muted small">Loading the take's angles…</p>;
  return (
    <div class="take-preview" data-testid="take-preview">
      <p class="small">
        “{t.name}”: {t.duration_s.toFixed(1)} s at {t.rate_hz.toFixed(0)} Hz ({t.frames} frames); the angle each finger
        bends, degrees. A gap in a line is a stretch the import could not fill.
      </p>
      <div class="take-preview__charts">
        {FINGERS.map((f, i) => (
          <figure key={f}>
            <figcaption>{FINGER_LABEL[f]}</figcaption>
            <Chart
              options={fingerOptions(i)}
              data={[t.t_s, t.angles_rad.map((row) => radToDeg(row[i]))]}
              height={110}
              label={`${FINGER_LABEL[f]}: the take's angle over time, degrees`}
              testId={`take-preview-${f}`}
            />
          </figure>
        ))}
      </div>
    </div>
  );
}
