// The teleop page: drives the robot over /ws/operator with the keyboard and the Gamepad API.
//
// One step at a time: a held key (or the pad's stick / d-pad while a bumper is held) sends
// the next step when the state reports the last one carried out. While the page holds
// control it pings every keepalive period, so the backend's deadman knows the page lives.
// The gamepad's bumper is its deadman: letting go of it, or the pad going away, sends an
// explicit stop. A tags (or answers a victim prompt with tag), B rejects, Start e-stops.
"use strict";

(function () {
  // The server moved the token from ?token= into an HttpOnly cookie and says here whether
  // it took it; the WebSocket handshake (same origin) carries the cookie.
  const configBlock = document.getElementById("hri-config");
  const config = configBlock ? JSON.parse(configBlock.textContent || "{}") : {};
  const $ = (id) => document.getElementById(id);
  const KEYS = {
    w: "forward", arrowup: "forward", s: "backward", arrowdown: "backward",
    a: "rotate_left", arrowleft: "rotate_left", d: "rotate_right", arrowright: "rotate_right",
    " ": "stop",
  };
  const PAD = { A: 0, B: 1, LB: 4, RB: 5, START: 9, UP: 12, DOWN: 13, LEFT: 14, RIGHT: 15 };

  const teleop = {
    ws: null, welcome: null, last: null, prompt: null, you: false, nextId: 1,
    pending: null, pendingSince: 0, keys: [], sent: { teleop: 0, stop: 0, ping: 0 },
    pad: { connected: false, deadman: false, action: null, buttons: {} }, errors: [],
  };
  window.teleop = teleop; // for the operator's curiosity and the browser tests

  function log(text) {
    const line = document.createElement("div");
    line.textContent = new Date().toLocaleTimeString() + " " + text;
    $("log").prepend(line);
    while ($("log").childElementCount > 40) $("log").lastChild.remove();
  }

  if (!config.role) {
    $("token-form").style.display = "block";
    if (config.tokenRejected) {
      $("token-form").querySelector("p").textContent =
        "That token is not one of this console's: enter an operator or experimenter token.";
    }
    $("controls").style.display = "none";
    $("token-form").addEventListener("submit", (event) => {
      event.preventDefault();
      const value = $("token-input").value.trim();
      const name = $("name-input").value.trim();
      if (name) window.sessionStorage.setItem("hri-name", name);
      else window.sessionStorage.removeItem("hri-name");
      if (value) window.location.search = "?token=" + encodeURIComponent(value);
    });
    return;
  }

  if (config.consoleUrl) $("console").src = config.consoleUrl;

  function send(message) {
    const ws = teleop.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return null;
    message.id = teleop.nextId++;
    ws.send(JSON.stringify(message));
    return message.id;
  }

  function drive(action) {
    if (action === "stop") {
      teleop.pending = null;
      if (send({ type: "teleop", action: "stop" }) !== null) teleop.sent.stop++;
      return;
    }
    if (!youDrive()) {
      const s = teleop.last;
      if (s && !teleop.warned) log(drivingOf(s).detail);
      teleop.warned = true;
      return;
    }
    teleop.warned = false;
    if (teleop.pending !== null && Date.now() - teleop.pendingSince < 3000) return;
    teleop.pending = send({ type: "teleop", action });
    teleop.pendingSince = Date.now();
    if (teleop.pending !== null) teleop.sent.teleop++;
  }

  // Answering needs driving control, as in the viser console: with nobody holding it, the
  // page takes it first (the server handles the two messages in order); while someone else
  // holds it the answer is theirs to give.
  function answer(response) {
    const prompt = teleop.prompt;
    if (!prompt) return false;
    if (!prompt.options.includes(response)) return false;
    const holder = teleop.last ? teleop.last.control.holder : null;
    if (!teleop.you) {
      if (holder) {
        log(`${holder} holds control and answers the prompts`);
        return true;
      }
      send({ type: "take_control" });
    }
    send({ type: "prompt_response", prompt_id: prompt.prompt_id, response });
    return true;
  }

  // Build a line of text and bold runs: every value from the server goes in as text
  // (textContent), never as markup, so a client's name cannot add elements to the page.
  function fill(element, parts) {
    element.replaceChildren();
    for (const part of parts) {
      if (part === "\n") {
        element.appendChild(document.createElement("br"));
      } else if (typeof part === "string") {
        element.appendChild(document.createTextNode(part));
      } else {
        const node = document.createElement(part.tag || "b");
        if (part.className) node.className = part.className;
        node.textContent = String(part.text);
        element.appendChild(node);
      }
    }
  }

  // Who drives: the state's one driving state, said as every console tab says it.
  function youDrive() {
    const s = teleop.last;
    return Boolean(s && s.driving === "operator" && s.control.you);
  }

  function drivingOf(s) {
    const takeover = s.operator_driving && s.mode !== "teleop";
    switch (s.driving) {
      case "estopped":
        return { title: "E-STOPPED" + (s.estop_by ? ` by ${s.estop_by}` : ""),
          detail: "Nothing moves; every drive control is off until an operator or the " +
            "experimenter presses Reset e-stop." };
      case "waiting_for_start":
        return { title: "WAITING FOR START",
          detail: "The robot does not move and the trial clock does not run until an operator " +
            "or the experimenter presses Start trial." };
      case "trial_ended":
        return { title: "TRIAL ENDED", detail: "The robot stands still; a new trial starts it again." };
      case "operator":
        if (s.control.you) {
          return { title: "YOU ARE DRIVING", who: "you", detail: !takeover
            ? "Teleop: your keys and buttons move the robot."
            : s.takeover_resolved
              ? "Take-over: your move went through. Press Hand back to robot when the robot may go on."
              : "Take-over: you drive until you press Hand back to robot." };
        }
        return { title: `${(s.control.holder || "an operator").toUpperCase()} IS DRIVING`,
          who: "other", detail: "Your keys are refused while they drive." };
      case "nobody":
        return { title: "NOBODY IS DRIVING", detail: takeover
          ? "A take-over waits for its driver: press Take control to drive, or hand back to the robot."
          : "Teleop mode: press Take control to drive." };
      default:
        return { title: `ROBOT DRIVING (${s.mode})`, detail: s.mode === "semi_auto"
          ? "The robot drives itself and asks you when it needs you; your keys are refused."
          : "The robot drives itself and asks nothing; your keys are refused." };
    }
  }

  function renderDriving() {
    const s = teleop.last;
    if (!s) return;
    const shown = drivingOf(s);
    $("driving").className = `${s.driving} ${shown.who || ""}`;
    $("driving").dataset.driving = s.driving;
    $("driving-title").textContent = shown.title;
    $("driving-detail").textContent = shown.detail;
    const drives = youDrive();
    for (const button of document.querySelectorAll(".drive button")) {
      if (button.dataset.action !== "stop") button.disabled = !drives;
    }
    $("tag").disabled = !drives && !teleop.prompt;
    $("hand-back").style.display = s.operator_driving && s.mode !== "teleop" && s.control.you
      ? "" : "none";
    if (document.activeElement !== $("mode")) $("mode").value = s.mode;
  }

  function renderStatus() {
    const s = teleop.last;
    if (!s) return;
    const pose = s.pose ? `(${s.pose.x}, ${s.pose.y}) facing ${s.pose.heading}` : "unknown";
    let holder = s.control.holder || "nobody";
    if (youDrive()) holder += " — you";
    else if (s.control.you) holder += " (this page; the robot drives, you answer its prompts)";
    fill($("status"), [
      "Mode ", { text: s.mode }, " · control: ", { text: holder }, "\n",
      `Pose ${pose} · `, s.moving ? { text: "moving" } : "stopped", "\n",
      "E-stop: ", s.estop ? { text: "LATCHED", className: "latched" } : "clear",
      ` · coverage ${s.coverage === null ? "unknown" : (s.coverage * 100).toFixed(1) + " %"} · victims ${s.victims.length}`,
    ]);
    $("status").dataset.pose = s.pose ? `${s.pose.x},${s.pose.y},${s.pose.heading}` : "";
    $("take").disabled = s.control.you;
    $("release").disabled = !s.control.you;
    renderDriving();
  }

  // The robot's faults and a reconnect to confirm, at the top of the page. The fault's text
  // is the robot's own words: it goes in with textContent, never as markup.
  function renderAlert() {
    const s = teleop.last;
    const faults = s && s.faults ? s.faults : [];
    const reconnect = Boolean(s && s.waiting_for_operator === "reconnect");
    const box = $("alert-text");
    box.replaceChildren();
    for (const fault of faults) {
      const line = document.createElement("div");
      line.className = "title";
      line.textContent = `⚠ ROBOT FAULT ${fault.code}: ${fault.text}`;
      const held = document.createElement("div");
      held.textContent = fault.latched
        ? "Every move is refused until an operator acknowledges it."
        : "Teleop may drive; the controller waits for an acknowledgement.";
      box.append(line, held);
    }
    if (reconnect) {
      const line = document.createElement("div");
      line.className = "title";
      line.textContent = "⚠ ROBOT LINK RECONNECTED: waiting for an operator";
      const what = document.createElement("div");
      what.textContent = "Its odometry may have been reset: keep the map or clear it. " +
        "Nothing moves until then.";
      box.append(line, what);
    }
    $("alert").style.display = faults.length || reconnect ? "block" : "none";
    $("ack-fault").style.display = faults.length ? "" : "none";
    $("reconnect-keep").style.display = reconnect ? "" : "none";
    $("reconnect-clear").style.display = reconnect ? "" : "none";
  }

  // The trial: why the robot stands still before Start, its clock, the summary after End.
  const REASONS = { operator: "ended by the operator", experimenter: "ended by the experimenter",
    time_limit: "the time limit was reached", robot_done: "the robot left the scene" };
  const two = (n) => String(n).padStart(2, "0");
  const clock = (t) => `${two(Math.floor(Math.floor(t) / 60))}:${two(Math.floor(t) % 60)}`;

  function renderTrial() {
    const trial = teleop.last ? teleop.last.trial : null;
    $("trial").style.display = trial ? "block" : "none";
    if (!trial) return;
    const state = trial.state;
    const sum = trial.summary || {};
    const unknown = (value, shown) => (value === null ? "unknown" : shown);
    $("trial").classList.toggle("waiting", state === "waiting_for_start");
    $("trial").dataset.state = state;
    fill($("trial-text"), state === "waiting_for_start"
      ? [{ text: "Press Start trial when you are ready." }]
      : state === "running"
        ? ["Trial running · ", { text: clock(trial.elapsed_s) },
          trial.remaining_s === null ? "" : ` · ${clock(trial.remaining_s)} left`]
        : [{ text: `Trial ended: ${REASONS[trial.end_reason] || trial.end_reason}` }, "\n",
          `Time ${clock(sum.elapsed_s)} · coverage `,
          unknown(sum.coverage, `${(sum.coverage * 100).toFixed(1)} %`), "\n",
          `Victims found ${sum.victims_found}`,
          sum.victims_in_scene === null ? "" : ` of ${sum.victims_in_scene}`,
          ` · false tags ${unknown(sum.false_tags, sum.false_tags)}`, "\n",
          `Collisions ${sum.collisions} · handovers ${sum.handovers} · moves ${sum.moves}`]);
    $("trial-start").style.display = state === "waiting_for_start" ? "" : "none";
    $("trial-end").style.display = state === "running" ? "" : "none";
  }

  // The answers in plain words (the protocol's values stay on the wire).
  const ANSWER_WORDS = { tag: "Tag victim", reject: "Reject", take_control: "Take control",
    N: "North", E: "East", S: "South", W: "West" };
  const PROMPT_WORDS = { victim: "a possible victim", direction: "which way to search",
    takeover: "the robot needs you to drive" };
  const TAKEOVER_WORDS = { take_control: "Take control (you drive)", reject: "Let the robot retry" };

  function renderPrompt() {
    const box = $("prompt");
    const prompt = teleop.prompt;
    if (!prompt) {
      box.style.display = "none";
      box.replaceChildren();
      return;
    }
    box.style.display = "block";
    const p = prompt.p === null ? "" : ` · p = ${prompt.p.toFixed(2)}`;
    const cell = prompt.cell ? ` · cell (${prompt.cell[0]}, ${prompt.cell[1]})` : "";
    fill(box, [
      { text: `Prompt ${prompt.prompt_id}: ${PROMPT_WORDS[prompt.kind] || prompt.kind}` },
      `${p}${cell}`, "\n",
      { tag: "span", text: prompt.reason, className: "reason" },
    ]);
    const row = document.createElement("div");
    row.className = "row";
    box.appendChild(row);
    for (const option of prompt.options) {
      const button = document.createElement("button");
      button.textContent = (prompt.kind === "takeover" ? TAKEOVER_WORDS : ANSWER_WORDS)[option]
        || option;
      button.dataset.response = option;
      button.addEventListener("click", () => answer(option));
      row.appendChild(button);
    }
  }

  function handle(message) {
    switch (message.type) {
      case "welcome":
        teleop.welcome = message;
        // The name typed at the token prompt, if any (else the console names the page
        // "Operator", "Operator 2" …).
        if (window.sessionStorage.getItem("hri-name")) {
          send({ type: "hello", client: window.sessionStorage.getItem("hri-name"), version: "1" });
        }
        log(`connected as ${message.role}`);
        break;
      case "state":
        teleop.last = message;
        teleop.you = message.control.you;
        if (teleop.pending !== null && message.last_command_id !== null &&
            message.last_command_id >= teleop.pending && !message.moving) {
          teleop.pending = null;
        }
        renderStatus();
        renderAlert();
        renderTrial();
        break;
      case "prompt":
        teleop.prompt = message;
        renderPrompt();
        log(`prompt ${message.prompt_id}: ${message.kind}`);
        break;
      case "prompt_closed":
        if (teleop.prompt && teleop.prompt.prompt_id === message.prompt_id) {
          teleop.prompt = null;
          renderPrompt();
        }
        break;
      case "error":
        teleop.errors.push(message);
        if (message.of === "teleop" && message.id === teleop.pending) teleop.pending = null;
        log(message.detail);
        break;
      case "event":
        if (message.kind === "deadman_stop") log(`deadman stop: ${message.data.detail}`);
        if (message.kind === "robot_fault") {
          log(`robot fault ${message.data.code}: ${message.data.text}`);
        }
        if (message.kind === "link_reconnected") log("robot link back: confirm the reconnect");
        if (message.kind === "trial_started") log(`trial started by ${message.data.by}`);
        if (message.kind === "trial_ended") log(`trial ended: ${message.data.reason}`);
        if (message.kind === "handed_back") log(`${message.data.by} handed back to the robot`);
        if (message.kind === "estop_changed") {
          log(message.data.latched ? `e-stop set by ${message.data.by}` : "e-stop reset");
        }
        break;
      default:
        break;
    }
  }

  function connect() {
    const scheme = window.location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${scheme}://${window.location.host}/ws/operator`);
    teleop.ws = ws;
    ws.addEventListener("message", (event) => handle(JSON.parse(event.data)));
    ws.addEventListener("close", () => {
      teleop.you = false;
      $("status").textContent = "disconnected; reconnecting …";
      setTimeout(connect, 1000);
    });
  }

  // -- buttons and keyboard -------------------------------------------------------------------
  $("take").addEventListener("click", () => send({ type: "take_control" }));
  $("release").addEventListener("click", () => send({ type: "release_control" }));
  $("hand-back").addEventListener("click", () => send({ type: "hand_back" }));
  // Changing the mode needs control: with nobody holding it the page takes it first (the
  // server handles the two messages in order).
  $("mode").addEventListener("change", () => {
    const s = teleop.last;
    if (s && !s.control.you && !s.control.holder) send({ type: "take_control" });
    send({ type: "set_mode", mode: $("mode").value });
    $("mode").blur();
  });
  $("tag").addEventListener("click", () => answer("tag") || send({ type: "tag" }));
  $("estop").addEventListener("click", () => send({ type: "estop" }));
  $("trial-start").addEventListener("click", () => send({ type: "start_trial" }));
  $("trial-end").addEventListener("click", () => send({ type: "end_trial" }));
  $("reset").addEventListener("click", () => send({ type: "reset_estop" }));
  $("ack-fault").addEventListener("click", () => send({ type: "ack_fault" }));
  $("reconnect-keep").addEventListener("click",
    () => send({ type: "confirm_reconnect", map: "keep" }));
  $("reconnect-clear").addEventListener("click",
    () => send({ type: "confirm_reconnect", map: "clear" }));
  for (const button of document.querySelectorAll(".drive button")) {
    button.addEventListener("click", () => drive(button.dataset.action));
  }

  window.addEventListener("keydown", (event) => {
    if (event.target instanceof HTMLInputElement) return;
    const action = KEYS[event.key.toLowerCase()];
    if (!action) return;
    event.preventDefault();
    if (event.repeat) return;
    if (action === "stop") {
      drive("stop");
      return;
    }
    teleop.keys = teleop.keys.filter((k) => k !== action).concat([action]);
    drive(action);
  });
  window.addEventListener("keyup", (event) => {
    const action = KEYS[event.key.toLowerCase()];
    if (action) teleop.keys = teleop.keys.filter((k) => k !== action);
  });
  window.addEventListener("blur", () => { teleop.keys = []; });

  // -- the gamepad ----------------------------------------------------------------------------
  function pressed(pad, index) {
    const button = pad.buttons[index];
    return Boolean(button && (button.pressed || button.value > 0.5));
  }

  function padAction(pad) {
    if (pressed(pad, PAD.UP)) return "forward";
    if (pressed(pad, PAD.DOWN)) return "backward";
    if (pressed(pad, PAD.LEFT)) return "rotate_left";
    if (pressed(pad, PAD.RIGHT)) return "rotate_right";
    const x = pad.axes[0] || 0;
    const y = pad.axes[1] || 0;
    if (Math.max(Math.abs(x), Math.abs(y)) < 0.5) return null;
    if (Math.abs(y) >= Math.abs(x)) return y < 0 ? "forward" : "backward";
    return x < 0 ? "rotate_left" : "rotate_right";
  }

  function padLost(why) {
    const had = teleop.pad;
    if (had.connected && had.deadman) drive("stop");
    teleop.pad = { connected: false, deadman: false, action: null, buttons: {} };
    $("pad").textContent = `No gamepad (${why}).`;
    $("pad").classList.remove("held");
    if (had.connected) log(`gamepad ${why}: stop`);
  }

  function pollPad() {
    const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()) : [];
    const pad = pads.find((p) => p && p.connected);
    if (!pad) {
      if (teleop.pad.connected) padLost("disconnected");
      return;
    }
    const state = teleop.pad;
    state.connected = true;
    const deadman = pressed(pad, PAD.LB) || pressed(pad, PAD.RB);
    if (state.deadman && !deadman) {
      drive("stop");
      log("deadman released: stop");
    }
    state.deadman = deadman;
    state.action = deadman ? padAction(pad) : null;
    for (const [name, index] of [["A", PAD.A], ["B", PAD.B], ["START", PAD.START]]) {
      const now = pressed(pad, index);
      if (now && !state.buttons[name]) {
        if (name === "A" && !answer("tag")) send({ type: "tag" });
        if (name === "B") answer("reject");
        if (name === "START") send({ type: "estop" });
      }
      state.buttons[name] = now;
    }
    $("pad").textContent = `${pad.id}: ` +
      (deadman ? `deadman held${state.action ? " · " + state.action : ""}` : "hold a bumper to drive");
    $("pad").classList.toggle("held", deadman);
  }
  window.addEventListener("gamepaddisconnected", () => padLost("disconnected"));

  // -- the clock --------------------------------------------------------------------------------
  setInterval(() => {
    pollPad();
    const held = teleop.pad.action || teleop.keys[teleop.keys.length - 1];
    if (held && teleop.pending === null) drive(held);
  }, 50);
  setInterval(() => {
    if (teleop.you && send({ type: "ping" }) !== null) teleop.sent.ping++;
  }, Math.max(50, Math.round((config.keepaliveMs || 200) * 0.6)));

  connect();
})();
