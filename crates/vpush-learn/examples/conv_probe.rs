use candle_core::{DType, Device, Tensor};
fn main() {
    let dev = &Device::Cpu;
    let n = 141;
    let chans = [2usize, 8, 16, 16, 32, 32];
    let mut size = 32;
    let mut x = Tensor::rand(0f32, 1f32, (n, 2, size, size), dev).unwrap();
    for k in 0..5 {
        let w = Tensor::rand(-0.1f32, 0.1f32, (chans[k + 1], chans[k], 3, 3), dev).unwrap();
        let t0 = std::time::Instant::now();
        let mut y = x.clone();
        for _ in 0..10 {
            y = x.conv2d(&w, 1, 1, 1, 1).unwrap();
        }
        let conv = t0.elapsed().as_secs_f64() * 100.0;
        let t0 = std::time::Instant::now();
        let mut z = y.clone();
        for _ in 0..10 {
            z = y.relu().unwrap().max_pool2d(2).unwrap();
        }
        let pool = t0.elapsed().as_secs_f64() * 100.0;
        println!("layer {k} size {size}: conv {conv:.2} ms, relu+pool {pool:.2} ms");
        x = z;
        size /= 2;
    }
    let _ = DType::F32;
}
