use argus_nn::*;
use rand::SeedableRng;
fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    for batch in [64usize, 1024] {
        let net = Net::init(Widths::PAPER, ACTIONS, &mut rng);
        let obs: Vec<f32> = (0..batch * IN_LEN).map(|i| (i % 7) as f32 / 7.0).collect();
        let d: Vec<f32> = vec![0.01; batch * ACTIONS];
        let mut ws = Workspace::default();
        let mut g = net.zeros_like();
        let mut adam = Adam::new(&net, 1e-4);
        let mut net2 = net.clone();
        let iters = if batch == 64 { 1500 } else { 30 };
        let t = std::time::Instant::now();
        for _ in 0..iters {
            net2.forward(&obs, batch, &mut ws);
            g.fill_zero();
            net2.backward(&obs, &d, &mut ws, &mut g);
            adam.step(&mut net2, &g);
        }
        let dt = t.elapsed().as_secs_f64() / iters as f64;
        println!(
            "batch {batch}: {:.2} ms/step, {:.0} samples/s",
            dt * 1e3,
            batch as f64 / dt
        );
    }
}
