import { useEffect, useState } from "preact/hooks";

/** The time, `performance.now()`, renewed every `ms`; `null` stops the clock. */
export function useNow(ms: number | null): number {
  const [now, setNow] = useState(performance.now());
  useEffect(() => {
    if (ms === null) return;
    const t = window.setInterval(() => setNow(performance.now()), ms);
    return () => window.clearInterval(t);
  }, [ms]);
  return now;
}
