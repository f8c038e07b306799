import type { Booking, Patient, Station } from "../../api/types";
import { formatTime } from "../../lib/time";

/** The station's bookings of today still to start, each with its start button. */
export function BookedToday({
  station,
  bookings,
  patients,
  highlight,
  busy,
  onStart,
}: {
  station: Station;
  bookings: Booking[];
  patients: Patient[] | undefined;
  /** The booking the address names (`?booking=`). */
  highlight: number | null;
  busy: boolean;
  onStart: (bookingId: number) => void;
}) {
  const patientCode = (id: number) => patients?.find((p) => p.id === id)?.code ?? `patient ${id}`;
  return (
    <section class="card" aria-labelledby="today-title">
      <h2 id="today-title">Booked today on {station.name}</h2>
      <ul class="today">
        {bookings.map((b) => (
          <li key={b.id} class={highlight === b.id ? "highlight" : ""}>
            <span>
              {formatTime(b.starts_at, false)}–{formatTime(b.ends_at, false)} · {patientCode(b.patient_id)} · {b.mode}
            </span>
            <button type="button" class="primary" disabled={busy} onClick={() => onStart(b.id)}>
              Start this booking
            </button>
          </li>
        ))}
      </ul>
    </section>
  );
}
