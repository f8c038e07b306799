/**
 * What a running measurement asks of the patient, large enough to read from a bed: the
 * active range test's "flex", "relax", "extend", "relax" with the seconds left in each
 * part, and the test's name where the patient only stays relaxed (docs/assessments.md).
 * It follows the protocol running in the loop (the samples' `instruction`), never a clock
 * of its own: a pause stops it, and it goes on where the protocol does.
 */
import type { Instruction } from "../../live/messages";
import { secondsLeft } from "../../live/session";

/** The words for each action of the active range test. */
export const ACTION_WORDS: Record<string, string> = {
  flex: "Flex your fingers as far as you can",
  relax: "Relax",
  extend: "Open your hand as far as you can",
};

/** The tests' names, as the patient's page calls them. */
export const TEST_NAMES: Record<string, string> = {
  active_range: "Active range of motion",
  passive_range: "Passive range of motion",
  resistance: "Resistance index",
};

export function PatientInstruction({ instruction }: { instruction: Instruction | null }) {
  if (instruction === null) return null;
  const test = TEST_NAMES[instruction.test] ?? instruction.test;
  const action = instruction.action;
  return (
    <section
      class={`card patient-instruction patient-instruction--${action ?? "still"}`}
      aria-label="What the patient is asked to do"
      data-testid="patient-instruction"
      data-action={action ?? ""}
    >
      <p class="muted small">{test}</p>
      <p class="instruction-words" aria-live="polite">
        {action === null ? "Stay relaxed: the glove moves your hand" : (ACTION_WORDS[action] ?? action)}
        {instruction.remaining_s === null ? null : (
          <span class="instruction-seconds" data-testid="instruction-seconds">
            {" "}
            — {secondsLeft(instruction.remaining_s)} s
          </span>
        )}
      </p>
    </section>
  );
}
