//! Decompress a gzip file with flate2's MultiGzDecoder (the backend chosen
//! at build time) and print the decompressed length, the CPU time of this
//! process and the wall time.
use std::io::Read;
fn cpu_s() -> f64 {
    let t = std::fs::read_to_string("/proc/self/stat").unwrap();
    let f: Vec<&str> = t.rsplit(')').next().unwrap().split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    ticks / 100.0
}
fn main() {
    let p = std::env::args().nth(1).unwrap();
    let raw = std::fs::read(&p).unwrap();
    let c0 = cpu_s();
    let t0 = std::time::Instant::now();
    let mut d =
        flate2::bufread::MultiGzDecoder::new(std::io::BufReader::with_capacity(1 << 18, &raw[..]));
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0usize;
    loop {
        let k = d.read(&mut buf).unwrap();
        if k == 0 {
            break;
        }
        n += k;
    }
    println!(
        "{n} bytes {:.3} s cpu {:.3} s wall",
        cpu_s() - c0,
        t0.elapsed().as_secs_f64()
    );
}
