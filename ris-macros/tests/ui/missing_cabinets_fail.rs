// Without `cabinets = N;` the macro points at the type's name and says what is missing.

ris_macros::ris_model! {
    struct Unsized;
    ball_inertia = true;
}

fn main() {}
