import type { Booking, Patient, Station } from "../../api/types";
import { addDays, formatDate, parseIso, weekdayName } from "../../lib/time";
import { BookingChip } from "./BookingChip";
import type { By, View } from "./slot";

export interface GridProps {
  view: View;
  by: By;
  from: Date;
  bookings: Booking[];
  stations: Station[];
  patients: Patient[];
  patientFilter: number | null;
  clashId: number | null;
  changed: () => void;
  setClash: (id: number | null) => void;
  patientById: Map<number, Patient>;
  stationById: Map<number, Station>;
}

/** The bookings as a table: a row per station (or patient), a column per day. */
export function ScheduleGrid(g: GridProps) {
  const groups: { id: number; label: string }[] =
    g.by === "station"
      ? g.stations.map((s) => ({ id: s.id, label: s.name }))
      : g.patients
          .filter((p) => !g.patientFilter || p.id === g.patientFilter)
          .map((p) => ({ id: p.id, label: p.code }));
  const key = (b: Booking) => (g.by === "station" ? b.station_id : b.patient_id);
  const days = g.view === "week" ? Array.from({ length: 7 }, (_, i) => addDays(g.from, i)) : [g.from];
  const inDay = (b: Booking, d: Date) => {
    const s = parseIso(b.starts_at);
    return s !== null && s >= d && s < addDays(d, 1);
  };
  if (groups.length === 0) return <p class="muted">Nothing to show.</p>;
  return (
    <div class="schedule-scroll">
      <table class={`schedule schedule--${g.view}`} data-testid="schedule">
        <thead>
          <tr>
            <th scope="col">{g.by === "station" ? "Station" : "Patient"}</th>
            {days.map((d) => (
              <th scope="col" key={d.getTime()}>
                {weekdayName(d)} {formatDate(d).slice(5)}
              </th>
            ))}
          </tr>
        </thead>
        <tbody>
          {groups.map((grp) => (
            <tr key={grp.id}>
              <th scope="row">{grp.label}</th>
              {days.map((d) => {
                const here = g.bookings.filter((b) => key(b) === grp.id && inDay(b, d));
                return (
                  <td key={d.getTime()}>
                    {here.length === 0 ? <span class="muted small">—</span> : null}
                    {here.map((b) => (
                      <BookingChip key={b.id} b={b} {...g} />
                    ))}
                  </td>
                );
              })}
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}
