// Evaluated in the viewer page by tests/browser.rs over the DevTools
// protocol: plays the animation, then moves the slider and the speed control
// through the page's own controls, and returns what it saw.
(async function () {
  const out = {};
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  const $ = (id) => document.getElementById(id);
  const changed = (a, b) => a.filter((x, i) => Math.abs(x - b[i]) > 0.01).length;
  const V = window.stopgoViewer;
  out.frames = V.frames();
  out.av_note = $("avnote").textContent;
  out.picked_note = $("picked").textContent;
  out.vehicles = V.positions().length;
  const p0 = V.positions();
  out.t_start = V.time();
  $("play").click();
  await sleep(2000);
  out.playing = V.playing();
  out.t_after_play = V.time();
  const p1 = V.positions();
  out.moved_while_playing = changed(p0, p1);
  out.frames_drawn = V.framesDrawn();
  out.mean_draw_ms = V.meanDrawMs();
  $("play").click();
  out.paused = !V.playing();
  const slider = $("slider");
  const target = Math.floor(V.frames() / 2);
  slider.value = String(target);
  slider.dispatchEvent(new Event("input", { bubbles: true }));
  out.slider_target = target;
  out.frame_after_slider = V.frame();
  out.t_after_slider = V.time();
  out.clock_after_slider = $("clock").textContent;
  out.moved_by_slider = changed(p1, V.positions());
  const speed = $("speed");
  speed.value = "16";
  speed.dispatchEvent(new Event("change", { bubbles: true }));
  const ta = V.time();
  $("play").click();
  await sleep(1000);
  $("play").click();
  out.advance_at_16x_s = V.time() - ta;
  return out;
})()
