//! The URScript syntax tree: statements and expressions, each carrying its source line.

use std::sync::Arc;

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `%`
    Rem,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `and` (short-circuit)
    And,
    /// `or` (short-circuit)
    Or,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Rem => "%",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

/// Unary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnOp {
    /// `-x`
    Neg,
    /// `not x`
    Not,
}

/// An expression with its line.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// The expression.
    pub kind: ExprKind,
    /// Source line.
    pub line: usize,
}

/// Expression kinds.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// Integer literal.
    Int(i64),
    /// Float literal.
    Float(f64),
    /// `True` / `False`.
    Bool(bool),
    /// String literal.
    Str(Arc<str>),
    /// `[a, b, …]`
    List(Vec<Expr>),
    /// `p[x, y, z, rx, ry, rz]`
    Pose(Vec<Expr>),
    /// A variable.
    Name(String),
    /// `f(args, name=value)`
    Call {
        /// Function name.
        name: String,
        /// Positional arguments.
        args: Vec<Expr>,
        /// Named arguments, in order.
        named: Vec<(String, Expr)>,
    },
    /// `base[index]`
    Index {
        /// The indexed value.
        base: Box<Expr>,
        /// The index.
        index: Box<Expr>,
    },
    /// `base.field` (pose fields `x`…`rz`).
    Field {
        /// The value.
        base: Box<Expr>,
        /// Field name.
        field: String,
    },
    /// Unary operation.
    Unary(UnOp, Box<Expr>),
    /// Binary operation.
    Binary(BinOp, Box<Expr>, Box<Expr>),
}

/// A function (`def`) or thread (`thread`) definition.
#[derive(Debug, PartialEq)]
pub struct FuncDef {
    /// Its name.
    pub name: String,
    /// Parameters with optional default values.
    pub params: Vec<(String, Option<Expr>)>,
    /// The body.
    pub body: Vec<Stmt>,
    /// Line of the `def`.
    pub line: usize,
    /// `sec` (secondary program) rather than `def`.
    pub secondary: bool,
}

/// Assignment targets.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// `x = …`
    Name(String),
    /// `x[i] = …`
    Index(String, Expr),
}

/// A statement with its line.
#[derive(Debug, PartialEq)]
pub struct Stmt {
    /// The statement.
    pub kind: StmtKind,
    /// Source line.
    pub line: usize,
}

/// Statement kinds.
#[derive(Debug, PartialEq)]
pub enum StmtKind {
    /// An expression evaluated for its effect (usually a call).
    Expr(Expr),
    /// `[global|local] target = value`
    Assign {
        /// What is assigned.
        target: Target,
        /// The value.
        value: Expr,
        /// `global` (true), `local` (false) or plain (`None`).
        scope: Option<bool>,
    },
    /// `if … elif … else … end`
    If {
        /// `(condition, body)` for `if` and each `elif`.
        branches: Vec<(Expr, Vec<Stmt>)>,
        /// The `else` body (empty when absent).
        otherwise: Vec<Stmt>,
    },
    /// `while cond: … end`
    While {
        /// Loop condition.
        cond: Expr,
        /// Body.
        body: Vec<Stmt>,
    },
    /// `def` / `sec`.
    Def(Arc<FuncDef>),
    /// `thread name(): … end`.
    Thread(Arc<FuncDef>),
    /// `handle = run name()`.
    Run {
        /// Variable receiving the thread handle.
        handle: String,
        /// `global` (true), `local` (false) or plain (`None`), as for an assignment.
        scope: Option<bool>,
        /// Thread name.
        thread: String,
    },
    /// `join handle`.
    Join(String),
    /// `kill handle`.
    Kill(String),
    /// `return [value]`.
    Return(Option<Expr>),
    /// `break`.
    Break,
    /// `continue`.
    Continue,
    /// `halt`: stops the program.
    Halt,
}
