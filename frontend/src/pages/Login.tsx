import { useState } from "preact/hooks";
import { FormMessage, TextField } from "../components/Field";
import { useSubmit } from "../lib/useSubmit";
import { checkLogin } from "../lib/validation";
import { login } from "../state/auth";

export function LoginPage({ message }: { message: string }) {
  const [username, setUsername] = useState("");
  const [password, setPassword] = useState("");
  const form = useSubmit({
    message: (info) =>
      // The server's sentence may already say when (it does today); say it once.
      info.status === 429 && info.retryAfterS !== null && !/try again/i.test(info.message)
        ? `${info.message} Try again in ${Math.ceil(info.retryAfterS)} s.`
        : info.message,
  });
  const { errors } = form;

  const submit = async (e: Event) => {
    e.preventDefault();
    const checked = checkLogin({ username, password });
    if (form.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
    const sent = await form.send(() => login(checked.value.username, checked.value.password));
    if (!sent.ok) setPassword("");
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
        <FormMessage message={form.message} rest={form.rest} />
        <button type="submit" class="primary" disabled={form.busy}>
          {form.busy ? "Logging in…" : "Log in"}
        </button>
        <p class="muted small">No account, or a forgotten password? An administrator of this clinic sets them.</p>
        <p class="muted small">Research and clinical-trial software, not a certified medical device.</p>
      </form>
    </main>
  );
}
