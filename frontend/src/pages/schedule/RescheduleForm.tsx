import { useState } from "preact/hooks";
import { api, unwrap } from "../../api/client";
import type { Booking, Station } from "../../api/types";
import { EntityPicker, stationName } from "../../components/EntityPicker";
import { FormMessage } from "../../components/Field";
import { useSubmit } from "../../lib/useSubmit";
import { checkSlot } from "../../lib/validation";
import { ClashMessage } from "./ClashMessage";
import { clashId, slotField, slotFields } from "./slot";
import { SlotFields } from "./SlotFields";

/** Move a booking to another slot or station; a clash is refused and named. */
export function RescheduleForm({
  b,
  stations,
  done,
  onClash,
}: {
  b: Booking;
  stations: Station[];
  done: () => void;
  onClash: (id: number | null) => void;
}) {
  const [slot, setSlot] = useState(() => slotFields(b));
  const [station, setStation] = useState(String(b.station_id));
  const form = useSubmit({
    field: slotField,
    message: (info) => (info.status === 409 ? `Not moved: ${info.message}.` : info.message),
  });
  const id = `resched-${b.id}`;

  const submit = async (e: Event) => {
    e.preventDefault();
    const s = checkSlot(slot);
    if (form.rejected(s.ok ? {} : s.errors) || !s.ok) return;
    const sent = await form.send(() =>
      unwrap(
        api.PATCH("/api/v1/bookings/{booking_id}", {
          params: { path: { booking_id: b.id } },
          body: { starts_at: s.value.starts_at, ends_at: s.value.ends_at, station_id: Number(station) },
        }),
      ),
    );
    if (sent.ok) done();
    else onClash(clashId(sent.info));
  };
  const { errors } = form;
  return (
    <form class="form reschedule" onSubmit={submit} noValidate>
      <SlotFields prefix={id} slot={slot} set={setSlot} errors={errors} durationSize={4} />
      <EntityPicker
        id={`${id}-station`}
        label="Station"
        error={errors.station}
        value={station}
        onChange={setStation}
        options={stations}
        name={stationName}
      />
      <FormMessage message={form.message} rest={form.rest} />
      <ClashMessage context={form.context} />
      <button type="submit" class="primary small">
        Move
      </button>
    </form>
  );
}
