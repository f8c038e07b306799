import { FINGERS } from "../../lib/fingers";
import type { LiveSession } from "../../live/session";

/** The safety alarms that say the glove's link failed. */
export const LINK_ALARMS = new Set(["link_lost", "frame_stale", "device_unhealthy"]);

/** The glove's connection as the console says it: readings arriving, missing, late, a link fault. */
export function gloveState(live: LiveSession, now: number, stream: string, status: string, lastLinkAlarm: string | null) {
  if (stream === "ended") return { level: "ok", text: "session ended" };
  if (live.newest === null) return { level: "warn", text: "waiting for the first reading" };
  const age = (now - live.lastSampleAt) / 1000;
  if (stream !== "live") return { level: "warn", text: `last reading ${age.toFixed(0)} s ago` };
  if (age > 1.5) return { level: "bad", text: `no reading for ${age.toFixed(0)} s` };
  if (status === "faulted" && lastLinkAlarm) return { level: "bad", text: `link fault: ${lastLinkAlarm.replaceAll("_", " ")}` };
  const missing = FINGERS.filter((_, i) => live.newest?.measured_rad[i] === null);
  if (missing.length) return { level: "warn", text: `no reading from: ${missing.join(", ")}` };
  return { level: "ok", text: "connected, readings arriving" };
}
