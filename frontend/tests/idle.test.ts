import { afterEach, describe, expect, it, vi } from "vitest";

const USER = { id: 1, username: "t", role: "therapist", full_name: "T", is_active: true };

/** A page in Node: timers, key listeners and the requests it sends (path, background). */
function fakePage(idleTimeoutS: number): { path: string; background: string | null }[] {
  const seen: { path: string; background: string | null }[] = [];
  vi.useFakeTimers(); // first: the page's window below takes the fake timers
  vi.stubGlobal("fetch", async (input: Request) => {
    seen.push({ path: new URL(input.url).pathname, background: input.headers.get("X-Pamdash-Background") });
    const body = { user: USER, csrf_token: "x", idle_timeout_s: idleTimeoutS };
    return new Response(JSON.stringify(body), { status: 200, headers: { "Content-Type": "application/json" } });
  });
  vi.stubGlobal("window", Object.assign(new EventTarget(), { setInterval, clearInterval, setTimeout, clearTimeout }));
  vi.stubGlobal("document", { visibilityState: "visible" });
  const NodeRequest = globalThis.Request;
  vi.stubGlobal(
    "Request",
    class extends NodeRequest {
      constructor(input: string | URL | Request, init?: RequestInit) {
        super(typeof input === "string" ? new URL(input, "http://pamdash.test") : input, init);
      }
    },
  );
  return seen;
}

describe("the idle logoff", () => {
  afterEach(() => {
    vi.unstubAllGlobals();
    vi.useRealTimers();
    vi.resetModules();
  });

  it("says durations as they are, never rounded", async () => {
    const { formatDuration } = await import("../src/state/auth");
    expect(formatDuration(90)).toBe("1 min 30 s");
    expect(formatDuration(900)).toBe("15 min");
    expect(formatDuration(59.6)).toBe("1 min");
    expect(formatDuration(45)).toBe("45 s");
  });

  it("counts watching a running session as presence, and idles out once it ends", async () => {
    const seen = fakePage(90);
    const auth = await import("../src/state/auth");
    await auth.restore();
    expect(auth.auth.get().kind).toBe("user");

    await vi.advanceTimersByTimeAsync(50_000); // 40 s left: warned, with the exact time
    expect(auth.idleWarning.get()).toBe(40);

    const stopWatching = auth.watchingLive();
    seen.length = 0;
    await vi.advanceTimersByTimeAsync(200_000); // more than twice the timeout, hands off
    expect(auth.auth.get().kind).toBe("user");
    expect(auth.idleWarning.get()).toBeNull();
    const presence = seen.filter((r) => r.path === "/api/v1/auth/me");
    expect(presence.length).toBeGreaterThanOrEqual(3); // the server hears of it too
    expect(presence.every((r) => r.background === null)).toBe(true);

    stopWatching();
    await vi.advanceTimersByTimeAsync(89_000);
    expect(auth.auth.get().kind).toBe("user");
    await vi.advanceTimersByTimeAsync(2_000);
    const after = auth.auth.get();
    expect(after.kind).toBe("anonymous");
    expect(after.kind === "anonymous" && after.message).toContain("after 1 min 30 s without activity");
  });
});
