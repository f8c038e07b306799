import { useEffect, useState } from "preact/hooks";
import { DAY_INPUT } from "../../components/Field";
import { dayProblem, formatDate, parseDay } from "../../lib/time";

/** The schedule's "go to a day": typed as YYYY-MM-DD, gone to on Enter or on leaving the field. */
export function DayJump({ day, go }: { day: string; go: (date: string) => void }) {
  const [text, setText] = useState(day);
  const [problem, setProblem] = useState("");
  useEffect(() => {
    setText(day);
    setProblem("");
  }, [day]);
  const jump = () => {
    const d = parseDay(text);
    if (d) go(formatDate(d));
    else setProblem(dayProblem(text));
  };
  return (
    <span class="inline">
      <label for="schedule-day">
        <span class="sr-only">Date</span>
      </label>
      <input
        {...DAY_INPUT}
        id="schedule-day"
        value={text}
        aria-invalid={Boolean(problem)}
        aria-describedby={problem ? "schedule-day-error" : undefined}
        onInput={(e) => {
          setText((e.currentTarget as HTMLInputElement).value);
          setProblem("");
        }}
        onChange={jump}
      />
      {problem ? (
        <small id="schedule-day-error" class="error" role="alert" data-testid="error-schedule-day">
          {problem}
        </small>
      ) : null}
    </span>
  );
}
