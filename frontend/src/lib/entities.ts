/** The lists the pickers choose from, loaded as the page needs them (`useAsync`). */
import { api, unwrap } from "../api/client";
import { useAsync } from "./useAsync";

/** The patients this login may see (every one for an admin). */
export const usePatients = () => useAsync(() => unwrap(api.GET("/api/v1/patients")), []);

/** Every account (admins only: the server refuses others). */
export const useUsers = () => useAsync(() => unwrap(api.GET("/api/v1/users")), []);

/** The stations, once (the console's tabs follow them by polling: `state/live.ts`). */
export const useStationList = () => useAsync(() => unwrap(api.GET("/api/v1/stations")), []);
