// face-api.js itself on one input, as the oracle for scripts/convert-models' numpy transcription
// of its FaceRecognitionNet (and so for models/perception/face_recognition.onnx).
//
//   npm pack @vladmandic/face-api@1.7.15 && tar xzf vladmandic-face-api-1.7.15.tgz
//   npm install @tensorflow/tfjs@4.22.0 @tensorflow/tfjs-backend-wasm@4.22.0 @tensorflow/tfjs-backend-webgl@4.22.0
//   python3 -c "import numpy as np; np.random.default_rng(0).uniform(0, 255, (1, 150, 150, 3)).astype('<f4').tofile('x.f32')"
//   NODE_PATH=node_modules node scripts/face-api-oracle.cjs package x.f32 y.json
//
// then compare y.json with `face_api_reference` of scripts/convert-models on the same input
// (2026-12-14: largest relative difference 1.0e-5, tfjs's CPU backend).
const fs = require('fs');
const path = require('path');
const [pkg, input, output] = process.argv.slice(2);
if (!pkg || !input || !output) {
  console.error('usage: node face-api-oracle.cjs PACKAGE_DIR INPUT.f32 OUTPUT.json');
  process.exit(2);
}
const faceapi = require(path.resolve(pkg, 'dist/face-api.node-wasm.js'));
const tf = faceapi.tf;
(async () => {
  await tf.setBackend('cpu');
  await tf.ready();
  const model = path.resolve(pkg, 'model/face_recognition_model');
  const manifest = JSON.parse(fs.readFileSync(model + '-weights_manifest.json'));
  const bin = fs.readFileSync(model + '.bin');
  const weights = tf.io.decodeWeights(bin.buffer.slice(bin.byteOffset, bin.byteOffset + bin.byteLength), manifest[0].weights);
  faceapi.nets.faceRecognitionNet.loadFromWeightMap(weights);
  const raw = fs.readFileSync(input);
  const x = tf.tensor4d(new Float32Array(raw.buffer, raw.byteOffset, raw.byteLength / 4), [1, 150, 150, 3]);
  const y = faceapi.nets.faceRecognitionNet.forwardInput(await faceapi.toNetInput(x));
  fs.writeFileSync(output, JSON.stringify(Array.from(await y.data())));
  console.log(`backend ${tf.getBackend()}: wrote ${output}`);
})();
