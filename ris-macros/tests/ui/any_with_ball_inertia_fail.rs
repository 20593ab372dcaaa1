// The any-N model has massless balls only: the error points at `any`.
ris_macros::ris_model! {
    pub struct Model;
    cabinets = any;
    ball_inertia = true;
}

fn main() {}
