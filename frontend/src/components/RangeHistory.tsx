import type { ComponentChildren } from "preact";
import type { components } from "../api/schema";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { formatDateTime } from "../lib/time";
import { formatDeg } from "../lib/units";

type MeasuredRange = components["schemas"]["MeasuredRangeOut"];

/** Range-of-motion records, one row each (flexion / extension per finger, in degrees), with
 * an optional last cell per row (a button). */
export function RangeHistory({
  ranges,
  action,
  testId,
}: {
  ranges: MeasuredRange[];
  action?: (r: MeasuredRange) => ComponentChildren;
  testId?: string;
}) {
  return (
    <table class="list" data-testid={testId}>
      <thead>
        <tr>
          <th scope="col">Measured</th>
          <th scope="col">Method</th>
          {FINGERS.map((f) => (
            <th key={f} scope="col">
              {FINGER_LABEL[f]} flex / ext
            </th>
          ))}
          {action ? <th scope="col" /> : null}
        </tr>
      </thead>
      <tbody>
        {ranges.map((r) => (
          <tr key={r.id}>
            <th scope="row">{formatDateTime(r.measured_at)}</th>
            <td>{r.source}</td>
            {FINGERS.map((f, i) => (
              <td key={f}>
                {formatDeg(r.flexion_rad[i])} / {formatDeg(r.extension_rad[i])}
              </td>
            ))}
            {action ? <td>{action(r)}</td> : null}
          </tr>
        ))}
      </tbody>
    </table>
  );
}
