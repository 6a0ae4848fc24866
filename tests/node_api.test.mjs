// The nodejs wasm package: every environment is usable from JS, and bad input throws an Error
// naming the problem instead of trapping.
import { test } from "node:test";
import assert from "node:assert/strict";
import { loadNodePackage } from "./helpers.mjs";

const se = loadNodePackage();

test("every environment resets, steps and renders from JS", () => {
  assert.deepEqual(se.envNames(), ["wall", "umaze", "medium", "teleport", "pusht"]);
  for (const name of se.envNames()) {
    const env = new se.Env(name);
    const s0 = env.reset(3);
    assert.equal(s0.length, env.stateNames().length, name);
    const step = env.step(0.5, -0.25);
    assert.equal(step.terminated, false);
    assert.equal(step.state.length, s0.length);
    const rgba = env.render(64);
    assert.equal(rgba.length, 64 * 64 * 4);
    assert.ok(new Set(rgba).size > 2, `${name}: frame is blank`);
    env.free();
  }
});

test("bad input throws a named Error and the env keeps working", () => {
  assert.throws(() => new se.Env("nope"), /unknown environment 'nope'/);
  const env = new se.Env("umaze");
  const s = env.reset(1);
  assert.throws(() => env.step(NaN, 0), /non-finite/);
  assert.throws(() => env.reset(-1), /seed must be a non-negative integer/);
  assert.throws(() => env.render(0), /size must be an integer/);
  assert.throws(() => env.setState([2, 1, 0, 0]), /inside a wall/);
  assert.throws(() => env.setState([1, 1]), /expected 4 values/);
  assert.throws(() => env.geodesic(2, 1, 8), /inside a wall/);
  assert.deepEqual(Array.from(env.state()), Array.from(s));
  const map = env.geodesic(1, 1, 4);
  assert.equal(map.grid.width, 40);
  assert.equal(map.distances.length, 40 * 40);
  env.free();
});
