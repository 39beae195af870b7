// World positions of every joint at every frame of a BVH file, as three.js's BVHLoader reads
// it: an independent reader for the tests (`cli/tests/threejs.rs`), CSV on stdout with the
// header `frame,joint,x,y,z`.
//
// Usage: THREE_DIR=target/threejs/node_modules/three node tools/threejs/bvh_positions.mjs clip.bvh
// (`.ci/run` installs three there: npm install --prefix target/threejs three@0.187.0)

import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { pathToFileURL } from 'node:url';

const file = process.argv[2];
const dir = resolve(process.env.THREE_DIR ?? 'target/threejs/node_modules/three');
const THREE = await import(pathToFileURL(`${dir}/build/three.module.js`).href);
const { BVHLoader } = await import(pathToFileURL(`${dir}/examples/jsm/loaders/BVHLoader.js`).href);

const text = readFileSync(file, 'utf8');
const result = new BVHLoader().parse(text);
const frameTime = parseFloat(/Frame\s*Time:\s*([^\s]+)/i.exec(text)[1]);
const frames = parseInt(/Frames:\s*(\d+)/i.exec(text)[1], 10);

const bones = result.skeleton.bones;
const root = bones[0];
const mixer = new THREE.AnimationMixer(root);
mixer.clipAction(result.clip).play();
const position = new THREE.Vector3();
const lines = ['frame,joint,x,y,z'];
for (let f = 0; f < frames; f++) {
	mixer.setTime(f * frameTime);
	root.updateMatrixWorld(true);
	for (const bone of bones) {
		if (bone.name === 'ENDSITE') continue;
		bone.getWorldPosition(position);
		lines.push(`${f},${bone.name},${position.x},${position.y},${position.z}`);
	}
}
process.stdout.write(lines.join('\n') + '\n');
