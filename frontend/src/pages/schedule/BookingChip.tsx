import { useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import type { Booking } from "../../api/types";
import { href } from "../../lib/router";
import { formatTime } from "../../lib/time";
import { useSubmit } from "../../lib/useSubmit";
import { RescheduleForm } from "./RescheduleForm";
import type { GridProps } from "./ScheduleGrid";
import { describe } from "./slot";

/** One booking in the schedule: its time, who or where, and start, reschedule, cancel. */
export function BookingChip({ b, by, clashId, changed, setClash, patientById, stationById, stations }: GridProps & { b: Booking }) {
  const [editing, setEditing] = useState(false);
  const cancelling = useSubmit();
  const other = by === "station" ? patientById.get(b.patient_id)?.code ?? `patient ${b.patient_id}` : stationById.get(b.station_id)?.name ?? `station ${b.station_id}`;
  const cancel = async () => {
    const sent = await cancelling.send(() =>
      unwrap(api.POST("/api/v1/bookings/{booking_id}/cancel", { params: { path: { booking_id: b.id } } })),
    );
    if (sent.ok) changed();
  };
  return (
    <article
      class={`booking booking--${b.status}${clashId === b.id ? " booking--clash" : ""}`}
      data-testid={`booking-${b.id}`}
      aria-label={`Booking ${formatTime(b.starts_at, false)}–${formatTime(b.ends_at, false)}, ${other}`}
    >
      <p class="booking-time">
        {formatTime(b.starts_at, false)}–{formatTime(b.ends_at, false)}
        {clashId === b.id ? <span class="badge badge--fault">clash</span> : null}
      </p>
      <p class="booking-who">{other}</p>
      <p class="small muted">{describe(b)}</p>
      {b.status !== "booked" ? <span class={`badge badge--${b.status}`}>{b.status}</span> : null}
      {b.status === "booked" ? (
        <div class="booking-actions">
          <a class="button small" href={href(["console", b.station_id], { booking: b.id })}>
            Start
          </a>
          <button type="button" class="small" onClick={() => setEditing(!editing)} aria-expanded={editing}>
            Reschedule
          </button>
          <button type="button" class="small danger-outline" onClick={() => void cancel()}>
            Cancel
          </button>
        </div>
      ) : null}
      {cancelling.message ? <p class="error small" role="alert">{cancelling.message}</p> : null}
      {editing ? (
        <RescheduleForm
          b={b}
          stations={stations}
          done={() => {
            setEditing(false);
            setClash(null);
            changed();
          }}
          onClash={setClash}
        />
      ) : null}
    </article>
  );
}
