//! A recursive-descent parser of scalar expressions into a [`Graph`].
//!
//! ```text
//! expr    := term (('+' | '−') term)*
//! term    := unary (('*' | '/') unary)*
//! unary   := ('−' | '+') unary | power
//! power   := primary (('^' | '**') unary)?          (right associative: a^b^c = a^(b^c))
//! primary := number | name | name '(' expr ')' | '(' expr ')'
//! ```
//!
//! `-x^2` is `-(x^2)`; `2^-1` is `0.5`. Names are symbols (states, parameters), the constant
//! `pi`, or functions ([`Func::NAMES`]). Constants are folded while parsing, so an expression of
//! parameters only is a number, and `log(-1)` is an error at its position.

use std::collections::HashMap;

use crate::graph::{FoldError, Func, Graph, Id, Span};

/// What a name stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Symbol {
    /// State `x_i`.
    State(u32),
    /// A number (a parameter).
    Value(f64),
}

/// A parse failure: the reason and the character range.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum ParseFailure {
    Syntax { reason: String, span: Span },
    Unknown { name: String, span: Span },
    Fold(FoldError),
}

impl From<FoldError> for ParseFailure {
    fn from(e: FoldError) -> Self {
        ParseFailure::Fold(e)
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    Op(char),
    Pow,
    LParen,
    RParen,
    End,
}

fn lex(text: &str) -> Result<Vec<(Tok, Span)>, ParseFailure> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0usize;
    let span = |a: usize, b: usize| Span {
        start: a as u32,
        end: b as u32,
    };
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            i = number_end(&chars, i);
            let s: String = chars[start..i].iter().collect();
            let v: f64 = s.parse().map_err(|_| ParseFailure::Syntax {
                reason: format!("`{s}` is not a number"),
                span: span(start, i),
            })?;
            out.push((Tok::Num(v), span(start, i)));
            continue;
        }
        if c.is_alphabetic() || c == '_' {
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push((Tok::Name(chars[start..i].iter().collect()), span(start, i)));
            continue;
        }
        let tok = match c {
            '*' if chars.get(i + 1) == Some(&'*') => {
                i += 1;
                Tok::Pow
            }
            '^' => Tok::Pow,
            '+' | '*' | '/' => Tok::Op(c),
            '-' | '−' => Tok::Op('-'),
            '×' | '·' => Tok::Op('*'),
            '÷' => Tok::Op('/'),
            '(' => Tok::LParen,
            ')' => Tok::RParen,
            _ => {
                return Err(ParseFailure::Syntax {
                    reason: format!("unexpected character `{c}`"),
                    span: span(start, start + 1),
                })
            }
        };
        i += 1;
        out.push((tok, span(start, i)));
    }
    out.push((Tok::End, span(chars.len(), chars.len())));
    Ok(out)
}

/// End of the number starting at `i`: digits, an optional fraction, an optional exponent.
fn number_end(chars: &[char], mut i: usize) -> usize {
    let digits = |i: &mut usize| {
        while *i < chars.len() && chars[*i].is_ascii_digit() {
            *i += 1;
        }
    };
    digits(&mut i);
    if i < chars.len() && chars[i] == '.' {
        i += 1;
        digits(&mut i);
    }
    if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
        let mut j = i + 1;
        if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
            j += 1;
        }
        if j < chars.len() && chars[j].is_ascii_digit() {
            i = j;
            digits(&mut i);
        }
    }
    i
}

struct Parser<'a> {
    toks: Vec<(Tok, Span)>,
    pos: usize,
    graph: &'a mut Graph,
    symbols: &'a HashMap<String, Symbol>,
}

/// Parses `text` into `graph`, resolving names with `symbols`; returns the root node.
pub(crate) fn parse_into(
    text: &str,
    graph: &mut Graph,
    symbols: &HashMap<String, Symbol>,
) -> Result<Id, ParseFailure> {
    let toks = lex(text)?;
    let mut p = Parser {
        toks,
        pos: 0,
        graph,
        symbols,
    };
    if matches!(p.peek(), Tok::End) {
        return Err(ParseFailure::Syntax {
            reason: "empty expression".into(),
            span: p.span(),
        });
    }
    let root = p.expr()?;
    match p.peek() {
        Tok::End => Ok(root),
        Tok::RParen => Err(p.syntax("unbalanced `)`")),
        _ => Err(p.syntax("expected an operator or the end of the expression")),
    }
}

impl Parser<'_> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    fn span(&self) -> Span {
        self.toks[self.pos].1
    }

    fn syntax(&self, reason: &str) -> ParseFailure {
        ParseFailure::Syntax {
            reason: reason.into(),
            span: self.span(),
        }
    }

    fn expr(&mut self) -> Result<Id, ParseFailure> {
        let mut lhs = self.term()?;
        while let Tok::Op(c @ ('+' | '-')) = *self.peek() {
            let sp = self.span();
            self.pos += 1;
            let rhs = self.term()?;
            lhs = if c == '+' {
                self.graph.add(lhs, rhs, sp)?
            } else {
                self.graph.sub(lhs, rhs, sp)?
            };
        }
        Ok(lhs)
    }

    fn term(&mut self) -> Result<Id, ParseFailure> {
        let mut lhs = self.unary()?;
        while let Tok::Op(c @ ('*' | '/')) = *self.peek() {
            let sp = self.span();
            self.pos += 1;
            let rhs = self.unary()?;
            lhs = if c == '*' {
                self.graph.mul(lhs, rhs, sp)?
            } else {
                self.graph.div(lhs, rhs, sp)?
            };
        }
        Ok(lhs)
    }

    fn unary(&mut self) -> Result<Id, ParseFailure> {
        match *self.peek() {
            Tok::Op('-') => {
                let sp = self.span();
                self.pos += 1;
                let a = self.unary()?;
                Ok(self.graph.neg(a, sp)?)
            }
            Tok::Op('+') => {
                self.pos += 1;
                self.unary()
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Id, ParseFailure> {
        let base = self.primary()?;
        if matches!(self.peek(), Tok::Pow) {
            let sp = self.span();
            self.pos += 1;
            let e = self.unary()?;
            return Ok(self.graph.pow(base, e, sp)?);
        }
        Ok(base)
    }

    fn primary(&mut self) -> Result<Id, ParseFailure> {
        let sp = self.span();
        match self.peek().clone() {
            Tok::Num(v) => {
                self.pos += 1;
                Ok(self.graph.konst(v, sp))
            }
            Tok::LParen => {
                self.pos += 1;
                let e = self.expr()?;
                self.close_paren(sp)?;
                Ok(e)
            }
            Tok::Name(name) => {
                self.pos += 1;
                self.name(name, sp)
            }
            Tok::End => Err(self.syntax("the expression ends where an operand is expected")),
            _ => Err(self.syntax("expected a number, a name or `(`")),
        }
    }

    fn close_paren(&mut self, open: Span) -> Result<(), ParseFailure> {
        if matches!(self.peek(), Tok::RParen) {
            self.pos += 1;
            Ok(())
        } else {
            Err(ParseFailure::Syntax {
                reason: "this `(` is not closed".into(),
                span: open,
            })
        }
    }

    fn name(&mut self, name: String, sp: Span) -> Result<Id, ParseFailure> {
        if matches!(self.peek(), Tok::LParen) {
            let Some(f) = Func::by_name(&name) else {
                return Err(ParseFailure::Syntax {
                    reason: format!("unknown function `{name}` (known: {})", Func::NAMES),
                    span: sp,
                });
            };
            let open = self.span();
            self.pos += 1;
            let a = self.expr()?;
            self.close_paren(open)?;
            let call_span = Span {
                start: sp.start,
                end: self.toks[self.pos - 1].1.end,
            };
            return Ok(self.graph.call(f, a, call_span)?);
        }
        match self.symbols.get(&name) {
            Some(Symbol::State(i)) => Ok(self.graph.var(*i, sp)),
            Some(Symbol::Value(v)) => Ok(self.graph.konst(*v, sp)),
            None if name == "pi" => Ok(self.graph.konst(std::f64::consts::PI, sp)),
            None if Func::by_name(&name).is_some() => Err(ParseFailure::Syntax {
                reason: format!("`{name}` is a function: write `{name}(…)`"),
                span: sp,
            }),
            None => Err(ParseFailure::Unknown { name, span: sp }),
        }
    }
}
