import type { Session, Station } from "../../api/types";
import { href, navigate } from "../../lib/router";
import { degreesInText } from "../../lib/units";
import type { LiveSession } from "../../live/session";
import { dismiss } from "../../state/live";

/** The session has ended: how, its summary, and a new session on the station. */
export function EndedPanel({
  live,
  session,
  status,
  station,
}: {
  live: LiveSession;
  session: Session | null;
  status: string;
  station: Station;
}) {
  return (
    <section class="ended-panel" aria-labelledby="ended-title" data-testid="ended-panel">
      <h2 id="ended-title">
        Session ended: {session?.status ?? status}
        {session?.end_reason ? <span class="muted"> ({degreesInText(session.end_reason)})</span> : null}
      </h2>
      <a class="button primary big" href={href(["sessions", live.runId])} data-testid="open-summary">
        Open the summary
      </a>{" "}
      <button
        type="button"
        class="big"
        onClick={() => {
          dismiss(live);
          navigate(["console", station.id]);
        }}
      >
        New session
      </button>
    </section>
  );
}
