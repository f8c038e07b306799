import { describe, expect, it } from "vitest";
import { ApiError } from "../src/api/client";
import { parseApiError } from "../src/lib/errors";
import { FormSubmission, type FormState, IDLE_FORM, type SubmitOptions } from "../src/lib/useSubmit";

/** A submission whose state is a plain object, as the hook's useState holds it. */
function form(options: SubmitOptions = {}): { state: FormState; submission: FormSubmission } {
  const held = { state: IDLE_FORM };
  const submission = new FormSubmission(
    () => options,
    (change) => {
      held.state = { ...held.state, ...change };
    },
  );
  return Object.assign(held, { submission });
}

const refused = (status: number, body: unknown) => Promise.reject(new ApiError(parseApiError(status, body)));

describe("a form's submission (useSubmit)", () => {
  it("routes a 422's detail[].loc to the form's fields, the rest to its message", async () => {
    const f = form({
      field: (p) => (p === "starts_at" ? "time" : p.startsWith("parameters.") ? p.slice("parameters.".length) : null),
    });
    const sent = await f.submission.send(() =>
      refused(422, {
        detail: [
          { loc: ["body", "starts_at"], msg: "Value error, must be in the future" },
          { loc: ["body", "parameters", "passive", "period_s"], msg: "Input should be greater than or equal to 2" },
          { loc: ["body", "parameters", "passive", "period_s"], msg: "Input should be a multiple of 0.5" },
          { loc: ["body", "station_id"], msg: "no such station" },
        ],
      }),
    );
    expect(sent.ok).toBe(false);
    expect(f.state.errors).toEqual({
      time: "must be in the future",
      period_s: "Input should be greater than or equal to 2; Input should be a multiple of 0.5",
    });
    expect(f.state.rest).toEqual(["station_id: no such station"]);
    expect(f.state.message).toBe("Some values were refused; see the marked fields.");
  });

  it("keeps the server's paths as field names without a map", async () => {
    const f = form();
    await f.submission.send(() => refused(422, { detail: [{ loc: ["body", "notes"], msg: "too long" }] }));
    expect(f.state.errors).toEqual({ notes: "too long" });
    expect(f.state.rest).toEqual([]);
  });

  it("shows a 409's sentence as the form's message, with its context", async () => {
    const f = form({ message: (info) => (info.status === 409 ? `Not booked: ${info.message}.` : info.message) });
    const sent = await f.submission.send(() =>
      refused(409, { detail: { message: "the station is already booked at that time", clashing_booking: { id: 4 } } }),
    );
    expect(f.state.message).toBe("Not booked: the station is already booked at that time.");
    expect(f.state.errors).toEqual({});
    expect(f.state.context).toEqual({ clashing_booking: { id: 4 } });
    expect(sent.ok ? null : sent.info.status).toBe(409);
  });

  it("puts a 409 beside the field it concerns when the form says so", async () => {
    const f = form({ conflictField: (info) => (info.status === 409 && /code/.test(info.message) ? "code" : null) });
    await f.submission.send(() => refused(409, { detail: "a patient with this code exists" }));
    expect(f.state.errors).toEqual({ code: "a patient with this code exists" });
    expect(f.state.message).toBe("");
  });

  it("is busy while the request runs, with its note, and not after", async () => {
    const f = form();
    let answer: (v: number) => void = () => undefined;
    const pending = f.submission.send(() => new Promise<number>((resolve) => (answer = resolve)), "Starting…");
    expect(f.state.busy).toBe(true);
    expect(f.state.note).toBe("Starting…");
    answer(7);
    expect(await pending).toEqual({ ok: true, value: 7 });
    expect(f.state.busy).toBe(false);
    expect(f.state.note).toBe("");

    const failing = f.submission.send(() => refused(500, null));
    expect(f.state.busy).toBe(true);
    await failing;
    expect(f.state.busy).toBe(false);
    expect(f.state.message).toBe("The server had an error; it has been logged.");
  });

  it("clears what the last refusal showed when sent again", async () => {
    const f = form();
    await f.submission.send(() => refused(422, { detail: [{ loc: ["body", "code"], msg: "taken" }] }));
    expect(f.state.errors).toEqual({ code: "taken" });
    await f.submission.send(() => Promise.resolve(null));
    expect(f.state).toEqual(IDLE_FORM);
  });

  it("rejects on the form's own checks, with its sentence, and clears them once they pass", () => {
    const f = form({ invalidMessage: "Please correct the marked fields." });
    expect(f.submission.rejected({ code: "3–32 letters" })).toBe(true);
    expect(f.state.errors).toEqual({ code: "3–32 letters" });
    expect(f.state.message).toBe("Please correct the marked fields.");
    expect(f.submission.rejected({})).toBe(false);
    expect(f.state.errors).toEqual({});
    expect(f.state.message).toBe("");
  });
});
