import { useState } from "preact/hooks";
import { errorInfo } from "../api/client";
import { FormMessage, TextField } from "../components/Field";
import { type FieldErrors, checkLogin } from "../lib/validation";
import { login } from "../state/auth";

export function LoginPage({ message }: { message: string }) {
  const [username, setUsername] = useState("");
  const [password, setPassword] = useState("");
  const [errors, setErrors] = useState<FieldErrors>({});
  const [failure, setFailure] = useState("");
  const [busy, setBusy] = useState(false);

  const submit = async (e: Event) => {
    e.preventDefault();
    const checked = checkLogin({ username, password });
    if (!checked.ok) {
      setErrors(checked.errors);
      return;
    }
    setErrors({});
    setFailure("");
    setBusy(true);
    try {
      await login(checked.value.username, checked.value.password);
    } catch (err) {
      const info = errorInfo(err);
      setFailure(
        // The server's sentence may already say when (it does today); say it once.
        info.status === 429 && info.retryAfterS !== null && !/try again/i.test(info.message)
          ? `${info.message} Try again in ${Math.ceil(info.retryAfterS)} s.`
          : info.message,
      );
      setPassword("");
    } finally {
      setBusy(false);
    }
  };

  return (
    <main class="login" id="main">
      <form class="card login-card" onSubmit={submit} noValidate aria-labelledby="login-title">
        <h1 id="login-title">pamdash</h1>
        <p class="muted">Soft robotic glove: therapist's dashboard</p>
        {message ? (
          <p class="notice" role="status" data-testid="login-notice">
            {message}
          </p>
        ) : null}
        <TextField
          id="username"
          label="Username"
          value={username}
          onInput={setUsername}
          error={errors.username}
          autoComplete="username"
          required
        />
        <TextField
          id="password"
          label="Password"
          type="password"
          value={password}
          onInput={setPassword}
          error={errors.password}
          autoComplete="current-password"
          required
        />
        <FormMessage message={failure} />
        <button type="submit" class="primary" disabled={busy}>
          {busy ? "Logging in…" : "Log in"}
        </button>
        <p class="muted small">No account, or a forgotten password? An administrator of this clinic sets them.</p>
        <p class="muted small">Research and clinical-trial software, not a certified medical device.</p>
      </form>
    </main>
  );
}
