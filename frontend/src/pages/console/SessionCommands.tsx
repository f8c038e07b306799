import { useState } from "preact/hooks";
import { STOP_DETAIL_MAX, STOP_REASONS, stopReason } from "./stopReasons";

export type Command = "pause" | "resume" | "stop" | "reset";

/** Pause, resume, and stop with a reason asked in the page (never a native dialog). */
export function SessionCommands({
  status,
  live,
  busy,
  command,
}: {
  status: string;
  /** The session runs, is paused or faulted: it can be stopped. */
  live: boolean;
  busy: boolean;
  command: (verb: Command, reason?: string) => Promise<void>;
}) {
  const [confirmStop, setConfirmStop] = useState(false);
  const [stopWhy, setStopWhy] = useState<string>(STOP_REASONS[0] ?? "");
  const [stopDetail, setStopDetail] = useState("");
  const send = (verb: Command, reason?: string) => void command(verb, reason).then(() => setConfirmStop(false));
  return (
    <div class="commands" role="group" aria-label="Session commands">
      {status === "running" ? (
        <button type="button" class="big" disabled={busy} onClick={() => send("pause")} data-testid="pause">
          Pause
        </button>
      ) : null}
      {status === "paused" ? (
        <button type="button" class="big primary" disabled={busy} onClick={() => send("resume")} data-testid="resume">
          Resume
        </button>
      ) : null}
      {live && !confirmStop ? (
        <button type="button" class="big" disabled={busy} onClick={() => setConfirmStop(true)} data-testid="stop">
          Stop session
        </button>
      ) : null}
      {live && confirmStop ? (
        <span class="confirm" role="group" aria-label="End the session">
          End the session now? Why:{" "}
          <select aria-label="Reason for stopping" value={stopWhy} onChange={(e) => setStopWhy((e.currentTarget as HTMLSelectElement).value)} data-testid="stop-reason">
            {STOP_REASONS.map((r) => (
              <option key={r} value={r}>
                {r}
              </option>
            ))}
          </select>{" "}
          <input
            type="text"
            aria-label="Details (optional)"
            placeholder="details (optional)"
            maxLength={STOP_DETAIL_MAX}
            value={stopDetail}
            onInput={(e) => setStopDetail((e.currentTarget as HTMLInputElement).value)}
            data-testid="stop-detail"
          />{" "}
          <button type="button" class="danger" onClick={() => send("stop", stopReason(stopWhy, stopDetail))} data-testid="stop-confirm">
            End session
          </button>{" "}
          <button type="button" onClick={() => setConfirmStop(false)}>
            Keep going
          </button>
        </span>
      ) : null}
    </div>
  );
}
