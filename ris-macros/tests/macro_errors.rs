//! The `ris_model!` macro's errors, as a user sees them: each bad invocation fails to
//! compile with a message that points at the offending token (the `0`, the unknown key,
//! the repeated key, the value neither an integer nor `any`, `any` with ball inertia, or
//! the type's name when `cabinets` is missing). (A good invocation in a user crate is
//! ris-core's test `user_model`.)

#[test]
fn macro_errors_point_at_the_users_tokens() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*_fail.rs");
}
