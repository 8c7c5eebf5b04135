// The study pages' script: the running trial's line kept live, and a chosen study file read
// into the text box. It writes with textContent and value only (never markup).
"use strict";

function formatSeconds(s) {
  const whole = Math.max(0, Math.floor(s));
  const minutes = Math.floor(whole / 60);
  const seconds = String(whole % 60).padStart(2, "0");
  return `${minutes}:${seconds}`;
}

function watchRunningTrial() {
  const box = document.getElementById("running");
  const line = document.getElementById("live-status");
  const start = document.getElementById("start-form");
  if (!box || !line) return;
  const url = box.dataset.trialUrl;
  let over = false;
  // The console's trial (/api/trial) says whether the robot waits for Start and how long
  // it has run; the study's trial says when it is over.
  function show(consoleTrial) {
    const limit = consoleTrial.time_limit_s;
    const of = limit ? ` of ${formatSeconds(limit)}` : "";
    if (consoleTrial.state === "waiting_for_start") {
      line.textContent = "waiting for Start: the robot does not move yet";
    } else if (consoleTrial.state === "running") {
      line.textContent = `running for ${formatSeconds(consoleTrial.elapsed_s)}${of}`;
    } else {
      line.textContent = `the console's trial ended after ${formatSeconds(consoleTrial.elapsed_s)}`;
    }
    if (start) start.style.display = consoleTrial.state === "waiting_for_start" ? "" : "none";
  }
  async function poll() {
    if (over) return;
    try {
      const reply = await fetch(url, { credentials: "same-origin", cache: "no-store" });
      if (reply.ok) {
        const trial = (await reply.json()).trial;
        if (trial.status !== "running") {
          over = true;
          line.textContent = `${trial.status}${trial.note ? ": " + trial.note : ""} (reload the page)`;
          box.classList.add("over");
          if (start) start.style.display = "none";
          return;
        }
      }
      const live = await fetch("/api/trial", { credentials: "same-origin", cache: "no-store" });
      if (live.ok) show(await live.json());
    } catch (error) {
      line.textContent = "the console does not answer";
    }
    setTimeout(poll, 500);
  }
  poll();
}

function readChosenStudyFile() {
  const input = document.getElementById("study-file");
  const text = document.getElementById("study-text");
  const name = document.getElementById("filename");
  if (!input || !text || !name) return;
  input.addEventListener("change", () => {
    const file = input.files && input.files[0];
    if (!file) return;
    file.text().then((content) => {
      text.value = content;
      name.value = file.name;
    });
  });
}

watchRunningTrial();
readChosenStudyFile();
