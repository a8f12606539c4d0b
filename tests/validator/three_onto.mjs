// Loads .glb files with three.js's GLTFLoader under node, textures included (used by
// tests/export_onto.rs: export onto B's own file must give the character back whole).
//
//   node three_onto.mjs FILE.glb...
//
// Node has no images: `self`, blob: fetches and createImageBitmap are stubbed so that
// GLTFLoader reads every image's bytes (a 1×1 bitmap stands in for the decoded image).
// Prints one JSON line per file: {file, skinned_meshes, bones, skeleton_bones, clips
// (names), tracks, unbound_tracks, textured_materials (materials with a base colour map
// whose image was read), uv_meshes (meshes with a uv attribute), image_bytes (bytes of
// every image read), warnings}. Exits 1 when a file cannot be loaded.

import { readFile } from "node:fs/promises";
import { resolveObjectURL } from "node:buffer";
import { PropertyBinding } from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

globalThis.self = globalThis;
let imageBytes = 0;
globalThis.createImageBitmap = async (blob) => {
  imageBytes += (await blob.arrayBuffer()).byteLength;
  return { width: 1, height: 1, close() {} };
};
const realFetch = globalThis.fetch;
globalThis.fetch = async (url, options) => {
  if (String(url).startsWith("blob:")) return new Response(resolveObjectURL(String(url)));
  return realFetch(url, options);
};

let logged = [];
for (const level of ["warn", "error"]) {
  console[level] = (...args) => logged.push(`${level}: ${args.map(String).join(" ")}`);
}

async function load(file) {
  const bytes = await readFile(file);
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  return new Promise((resolve, reject) => new GLTFLoader().parse(buffer, "", resolve, reject));
}

async function describe(file) {
  logged = [];
  imageBytes = 0;
  const gltf = await load(file);
  let skinnedMeshes = 0;
  let bones = 0;
  let uvMeshes = 0;
  const skeletons = [];
  const textured = new Set();
  gltf.scene.traverse((object) => {
    if (object.isSkinnedMesh) {
      skinnedMeshes += 1;
      skeletons.push(object.skeleton.bones.length);
    }
    if (object.isBone) bones += 1;
    if (object.isMesh) {
      if (object.geometry.attributes.uv) uvMeshes += 1;
      for (const m of [object.material].flat()) {
        if (m.map && m.map.image) textured.add(m.uuid);
      }
    }
  });
  let unbound = 0;
  for (const clip of gltf.animations) {
    for (const track of clip.tracks) {
      const parsed = PropertyBinding.parseTrackName(track.name);
      const node = PropertyBinding.findNode(gltf.scene, parsed.nodeName);
      if (!node || node[parsed.propertyName] === undefined) unbound += 1;
    }
  }
  return {
    file,
    skinned_meshes: skinnedMeshes,
    bones,
    skeleton_bones: skeletons,
    clips: gltf.animations.map((c) => c.name),
    tracks: gltf.animations.map((c) => c.tracks.length),
    unbound_tracks: unbound,
    textured_materials: textured.size,
    uv_meshes: uvMeshes,
    image_bytes: imageBytes,
    warnings: logged,
  };
}

let failed = false;
for (const file of process.argv.slice(2)) {
  try {
    console.log(JSON.stringify(await describe(file)));
  } catch (error) {
    failed = true;
    console.log(JSON.stringify({ file, error: `cannot load: ${error?.stack ?? error}`, warnings: logged }));
  }
}
process.exit(failed ? 1 : 0);
