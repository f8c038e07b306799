import type { Take } from "../../api/types";
import { degreesInText } from "../../lib/units";

/** After an upload: what the import found wrong (an occluded marker) and what it did
 * (gaps filled), in the server's words. */
export function TakeReport({ take }: { take: Take }) {
  if (take.bad.length === 0 && take.notes.length === 0) return null;
  return (
    <div class="take-report" data-testid="take-report">
      {take.bad.length > 0 ? (
        <>
          <p class="small">
            <strong>Check before using it:</strong>
          </p>
          <ul class="small">
            {take.bad.map((b) => (
              <li key={b}>{degreesInText(b)}</li>
            ))}
          </ul>
        </>
      ) : null}
      {take.notes.length > 0 ? (
        <>
          <p class="small">What the import did:</p>
          <ul class="small muted">
            {take.notes.map((n) => (
              <li key={n}>{degreesInText(n)}</li>
            ))}
          </ul>
        </>
      ) : null}
    </div>
  );
}
