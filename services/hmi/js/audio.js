// The confirmation chime: two rising notes for an accepted press, two falling ones otherwise.
// Where the browser holds the audio back until a click, a button asks for one.

export function createChime(state) {
  const audio = (() => {
    try { return new AudioContext(); } catch { return null; }
  })();
  const audioStateNow = () => (audio ? audio.state : "unavailable");
  state.audioState = audioStateNow();
  if (audio && audio.state !== "running") {
    const gate = document.getElementById("sound-gate");
    gate.hidden = false;
    gate.addEventListener("click", () => audio.resume().then(() => { gate.hidden = true; state.audioState = audioStateNow(); }));
  }

  // Sound it; false (and counted in state.soundsBlocked) when the audio is not running.
  function play(accepted) {
    state.audioState = audioStateNow();
    if (!audio || audio.state !== "running") { state.soundsBlocked += 1; return false; }
    const t0 = audio.currentTime;
    const notes = accepted ? [[880, 0], [1320, 0.12]] : [[330, 0], [262, 0.15]];
    for (const [f, dt] of notes) {
      const osc = audio.createOscillator(), gain = audio.createGain();
      osc.type = accepted ? "sine" : "square";
      osc.frequency.value = f;
      gain.gain.setValueAtTime(0.0001, t0 + dt);
      gain.gain.exponentialRampToValueAtTime(0.25, t0 + dt + 0.02);
      gain.gain.exponentialRampToValueAtTime(0.0001, t0 + dt + 0.22);
      osc.connect(gain).connect(audio.destination);
      osc.start(t0 + dt);
      osc.stop(t0 + dt + 0.25);
    }
    if (accepted) state.soundsPlayed += 1;
    return true;
  }

  return { play };
}
