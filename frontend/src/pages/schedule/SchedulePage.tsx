/**
 * The schedule: a day's or a week's bookings per station or per patient; book,
 * reschedule, cancel. A clash is the server's 409 with the clashing booking, which
 * is shown beside the form and marked in the schedule, never silently dropped.
 */
import { useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import { usePatients } from "../../lib/entities";
import { href, navigate } from "../../lib/router";
import { useStore } from "../../lib/store";
import { addDays, formatDate, parseDay, parseIso, weekdayName, weekStart } from "../../lib/time";
import { useAsync } from "../../lib/useAsync";
import { stations as stationsStore } from "../../state/live";
import { BookingForm } from "./BookingForm";
import { DayJump } from "./DayJump";
import { ScheduleGrid } from "./ScheduleGrid";
import type { By, View } from "./slot";

export function SchedulePage({ query }: { query: URLSearchParams }) {
  const view: View = query.get("view") === "week" ? "week" : "day";
  const by: By = query.get("by") === "patient" ? "patient" : "station";
  const day = parseDay(query.get("date")) ?? parseDay(formatDate(new Date())) ?? new Date();
  const patientFilter = Number(query.get("patient")) || null;
  const from = view === "week" ? weekStart(day) : day;
  const to = addDays(from, view === "week" ? 7 : 1);
  const stations = useStore(stationsStore);
  const patients = usePatients();
  const bookings = useAsync(
    () =>
      unwrap(
        api.GET("/api/v1/bookings", {
          params: {
            query: {
              start: from.toISOString(),
              end: to.toISOString(),
              ...(patientFilter ? { patient_id: patientFilter } : {}),
            },
          },
        }),
      ),
    [from.getTime(), to.getTime(), patientFilter],
  );
  const [clashId, setClashId] = useState<number | null>(null);

  const go = (p: Partial<{ view: View; by: By; date: string }>) => {
    const q: Record<string, string> = { view, by, date: formatDate(day), ...p };
    if (patientFilter) q.patient = String(patientFilter);
    navigate(["schedule"], q);
  };
  const step = view === "week" ? 7 : 1;
  const patientById = new Map((patients.data ?? []).map((p) => [p.id, p]));
  const stationById = new Map(stations.map((s) => [s.id, s]));

  return (
    <div class="page">
      <div class="page-head">
        <h1>Schedule</h1>
      </div>
      <div class="toolbar" role="toolbar" aria-label="Schedule view">
        <div class="segmented" role="group" aria-label="Period">
          <button type="button" aria-pressed={view === "day"} onClick={() => go({ view: "day" })}>
            Day
          </button>
          <button type="button" aria-pressed={view === "week"} onClick={() => go({ view: "week" })}>
            Week
          </button>
        </div>
        <button type="button" onClick={() => go({ date: formatDate(addDays(day, -step)) })} aria-label={`Previous ${view}`}>
          ‹
        </button>
        <button type="button" onClick={() => go({ date: formatDate(new Date()) })}>
          Today
        </button>
        <button type="button" onClick={() => go({ date: formatDate(addDays(day, step)) })} aria-label={`Next ${view}`}>
          ›
        </button>
        <DayJump day={formatDate(day)} go={(date) => go({ date })} />
        <div class="segmented" role="group" aria-label="Rows">
          <button type="button" aria-pressed={by === "station"} onClick={() => go({ by: "station" })}>
            Per station
          </button>
          <button type="button" aria-pressed={by === "patient"} onClick={() => go({ by: "patient" })}>
            Per patient
          </button>
        </div>
        {patientFilter ? (
          <a href={href(["schedule"], { view, by, date: formatDate(day) })}>
            Showing {patientById.get(patientFilter)?.code ?? `patient ${patientFilter}`} only · show all
          </a>
        ) : null}
      </div>

      <h2 class="period-title">
        {view === "day"
          ? `${weekdayName(day)} ${formatDate(day)}`
          : `Week of ${formatDate(from)} – ${formatDate(addDays(to, -1))}`}
      </h2>
      {bookings.error ? <p class="error" role="alert">{bookings.error}</p> : null}
      {bookings.data ? (
        <ScheduleGrid
          view={view}
          by={by}
          from={from}
          bookings={bookings.data}
          stations={stations}
          patients={patients.data ?? []}
          patientFilter={patientFilter}
          clashId={clashId}
          changed={bookings.reload}
          setClash={setClashId}
          patientById={patientById}
          stationById={stationById}
        />
      ) : (
        <p class="muted">Loading…</p>
      )}

      <section class="card" aria-labelledby="book-title">
        <h2 id="book-title">Book a session</h2>
        <BookingForm
          patients={patients.data ?? []}
          stations={stations}
          day={day}
          defaultPatient={patientFilter}
          planId={Number(query.get("plan")) || null}
          onBooked={(b) => {
            setClashId(null);
            bookings.reload();
            go({ date: formatDate(parseIso(b.starts_at) ?? day) });
          }}
          onClash={setClashId}
          patientById={patientById}
          stationById={stationById}
        />
      </section>
    </div>
  );
}
