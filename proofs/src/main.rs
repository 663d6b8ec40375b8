use symbolica::prelude::*;
fn main() {
    let x = parse!("x");
    let y = parse!("y");
    let one = Atom::num(1);
    let half = Atom::num(1) / Atom::num(2);
    let e = (&x + &one) * (&y - &half);
    let p = x.pow(3);
    println!("{} {} {}", e.expand(), p, p == parse!("x^3"));
    let neg = (-(&x * &half)).expand();
    println!("{neg}");
    let f = e.expand().replace(parse!("x")).with(parse!("y+1"));
    println!("{}", f.expand());
    let fac = parse!("x^2-1").factor();
    println!("{fac}");
}
