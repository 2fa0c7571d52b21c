// tfjs itself (its CPU backend) on a tfjs graph model, as the oracle for scripts/convert-models' tfjs
// converter: writes the named nodes' outputs (NHWC, float32) to OUT_DIR/0.f32, 1.f32, ...
//
//   NODE_PATH=CACHE/tfjs/node_modules node scripts/tfjs-oracle.cjs MODEL.json INPUT.f32 1,512,512,3 OUT_DIR NODE...
const fs = require('fs');
const tf = require('@tensorflow/tfjs');
const [modelJson, input, shape, outDir, ...names] = process.argv.slice(2);
(async () => {
  await tf.setBackend('cpu');
  await tf.ready();
  const m = JSON.parse(fs.readFileSync(modelJson));
  const dir = require('path').dirname(modelJson);
  const bins = m.weightsManifest.flatMap((g) => g.paths.map((p) => fs.readFileSync(dir + '/' + p)));
  const buf = Buffer.concat(bins);
  const model = await tf.loadGraphModel(tf.io.fromMemory({
    modelTopology: m.modelTopology,
    weightSpecs: m.weightsManifest.flatMap((g) => g.weights),
    weightData: buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength),
  }));
  const raw = fs.readFileSync(input);
  const x = tf.tensor(new Float32Array(raw.buffer, raw.byteOffset, raw.byteLength / 4), shape.split(',').map(Number));
  const ys = model.execute(x, names);
  for (let i = 0; i < names.length; i++) {
    const y = Array.isArray(ys) ? ys[i] : ys;
    fs.writeFileSync(`${outDir}/${i}.f32`, Buffer.from((await y.data()).buffer));
    console.log(names[i], y.shape.join('x'));
  }
})();
