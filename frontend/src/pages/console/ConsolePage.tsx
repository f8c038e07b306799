/**
 * The session console: choose the mode, the parameters and the controller, start;
 * then, live: status and commands, per-finger plots, the 3D hand, Table 3's statistics
 * as they fill in, safety events, and the state of the glove and of the stream.
 */
import { href } from "../../lib/router";
import { useStore } from "../../lib/store";
import { followed, stations as stationsStore } from "../../state/live";
import { LiveConsole } from "./LiveConsole";
import { StartPanel } from "./StartPanel";

export function ConsolePage({ stationId, query }: { stationId: number | null; query: URLSearchParams }) {
  const stations = useStore(stationsStore);
  const sessions = useStore(followed);
  const selected = stations.find((s) => s.id === stationId) ?? stations[0];
  const live = selected ? sessions.find((s) => s.info.get().stationId === selected.id) : undefined;

  if (stations.length === 0) return <p class="page muted">Loading the stations…</p>;
  if (!selected) return <p class="page error">No such station.</p>;
  return (
    <div class="page page--console">
      <nav class="station-tabs" aria-label="Stations">
        {stations.map((s) => (
          <a
            key={s.id}
            href={href(["console", s.id])}
            aria-current={s.id === selected.id ? "page" : undefined}
            class="station-tab"
          >
            {s.name}
            <span class="muted small"> · {s.driver_type}</span>
            {s.run_status ? <span class={`badge badge--${s.run_status}`}>{s.run_status}</span> : null}
          </a>
        ))}
      </nav>
      {live ? (
        <LiveConsole key={live.runId} live={live} station={selected} />
      ) : (
        <StartPanel station={selected} query={query} />
      )}
    </div>
  );
}
