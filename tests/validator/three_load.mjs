// Loads exported .glb files with three.js's GLTFLoader under node (used by
// tests/three_load.rs), to show that a real engine reads our exports.
//
//   node three_load.mjs FILE.glb...
//
// Prints one JSON line per file: {file, skinned_meshes, bones, skeleton_bones, clips,
// durations, tracks, unbound_tracks, end_positions, warnings}. skinned_meshes and bones
// count the scene's objects with isSkinnedMesh and isBone; skeleton_bones lists, per
// SkinnedMesh, the bones of its skeleton; durations and tracks list each clip's duration
// (s) and track count. unbound_tracks counts the tracks whose target node or property
// three.js cannot find in the scene. end_positions holds the world position (metres) of
// each bone of the first SkinnedMesh's skeleton, in skin order, once an AnimationMixer
// has played the first clip once to its end (so the last key), or null without a clip.
// warnings holds what three.js logged with console.warn/console.error while loading and
// playing. Exits 1 when any file cannot be read or loaded.

import { readFile } from "node:fs/promises";
import { AnimationMixer, LoopOnce, PropertyBinding, Vector3 } from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

// three.js reports problems through the console; collect them per file.
let logged = [];
for (const level of ["warn", "error"]) {
  console[level] = (...args) => logged.push(`${level}: ${args.map(String).join(" ")}`);
}

/** Parses one .glb with GLTFLoader. */
async function load(file) {
  const bytes = await readFile(file);
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  return new Promise((resolve, reject) => new GLTFLoader().parse(buffer, "", resolve, reject));
}

/** The tracks of `clips` whose target node or property is missing under `root`. */
function unboundTracks(root, clips) {
  let unbound = 0;
  for (const clip of clips) {
    for (const track of clip.tracks) {
      const parsed = PropertyBinding.parseTrackName(track.name);
      const node = PropertyBinding.findNode(root, parsed.nodeName);
      if (!node || node[parsed.propertyName] === undefined) unbound += 1;
    }
  }
  return unbound;
}

/** World positions of `skeleton`'s bones after playing `clip` once to its end. */
function endPositions(root, skeleton, clip) {
  const mixer = new AnimationMixer(root);
  const action = mixer.clipAction(clip);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
  mixer.update(clip.duration);
  root.updateMatrixWorld(true);
  return skeleton.bones.map((bone) => bone.getWorldPosition(new Vector3()).toArray());
}

async function describe(file) {
  logged = [];
  const gltf = await load(file);
  let skinnedMeshes = 0;
  let bones = 0;
  const skeletons = [];
  gltf.scene.traverse((object) => {
    if (object.isSkinnedMesh) {
      skinnedMeshes += 1;
      skeletons.push(object.skeleton);
    }
    if (object.isBone) bones += 1;
  });
  const clips = gltf.animations;
  return {
    file,
    skinned_meshes: skinnedMeshes,
    bones,
    skeleton_bones: skeletons.map((s) => s.bones.length),
    clips: clips.length,
    durations: clips.map((c) => c.duration),
    tracks: clips.map((c) => c.tracks.length),
    unbound_tracks: unboundTracks(gltf.scene, clips),
    end_positions:
      skeletons.length > 0 && clips.length > 0
        ? endPositions(gltf.scene, skeletons[0], clips[0])
        : null,
    warnings: logged,
  };
}

const files = process.argv.slice(2);
if (files.length === 0) {
  process.stderr.write("usage: node three_load.mjs FILE.glb...\n");
  process.exit(2);
}
let failed = false;
for (const file of files) {
  try {
    console.log(JSON.stringify(await describe(file)));
  } catch (error) {
    failed = true;
    console.log(JSON.stringify({ file, error: `cannot load: ${error?.stack ?? error}`, warnings: logged }));
  }
}
process.exit(failed ? 1 : 0);
